"""The `[services.learner]` block: where models go, the features and loss of thesis 3.3, the training protocol
of thesis 3.3.3, and the hyper-parameter search of thesis 3.3.4 (with the fixes of thesis 5.2.2)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from lab_config.service_block import ServiceConfig
from protocols.model_shelf import DEFAULT_MODELS_DIR


class TrainingProtocol(BaseModel):
    """Thesis 3.3.3: 20 epochs of 500 training steps and 100 validation steps. Here each epoch ends with the loss
    on the whole validation set: 100 minibatches of 32 are 3,200 draws from a set of some hundred pushes, an
    estimate of the same number with sampling noise added."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    epochs_count: int = Field(default=20, ge=1, le=10_000, description="thesis 3.3.3")
    train_steps_count: int = Field(default=500, ge=1, le=1_000_000, description="per epoch, thesis 3.3.3")
    batch_size_count: int = Field(
        default=32, ge=1, le=65_536, description="samples per step: the thesis names steps, not a batch size"
    )


class SearchConfig(BaseModel):
    """Thesis 3.3.4 / table 3.2, with what thesis 5.2.2 found wrong fixed: a trial scores the mean of several
    training runs, plus a penalty for validation loss above training loss (overfitting)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    trials_count: int = Field(default=600, ge=1, le=100_000, description="thesis 3.3.4: 600")
    runs_per_trial_count: int = Field(default=3, ge=1, le=100, description="training runs averaged per trial")
    overfit_penalty_ratio: float = Field(
        default=0.5, ge=0, le=10, description="score = val + ratio * max(0, val - train) (SE(2) losses)"
    )
    storage: str = Field(
        default="sqlite:///runs/search.sqlite3", min_length=1, description="any Optuna storage URL (PostgreSQL too)"
    )
    heartbeat_interval_s: float = Field(default=5.0, gt=0, le=3600, description="Optuna heartbeat of a trial")
    grace_period_s: float = Field(
        default=20.0, gt=0, le=86_400, description="a trial without heartbeat this long is stale (its worker died)"
    )
    workers_count: int = Field(default=2, ge=1, le=256, description="worker processes on this machine")
    prune_startup_trials_count: int = Field(
        default=20, ge=-1, le=100_000, description="finished trials before median pruning starts; -1: never prune"
    )
    prune_after_epochs_count: int = Field(default=4, ge=0, le=10_000, description="epochs a trial always runs")
    protocol: TrainingProtocol = Field(
        default=TrainingProtocol(epochs_count=10, train_steps_count=100),
        description="per training run of a trial: 1,000 steps (1.9 s for the space's average net here), so 600 "
        "trials x 3 runs fit 30 min on 2 workers; the winner is trained again on the thesis protocol",
    )


class UncertaintyConfig(BaseModel):
    """The models with uncertainty (services/learner/probabilistic.py)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    ensemble_members_count: int = Field(
        default=5, ge=2, le=100, description="deep-ensemble members (Lakshminarayanan et al. 2017: 5)"
    )
    gp_inducing_count: int = Field(
        default=256, ge=4, le=4096, description="inducing points per output of the sparse GP (Titsias 2009)"
    )
    gp_iterations_count: int = Field(
        default=150, ge=1, le=100_000, description="Adam steps on the GP's collapsed bound (converged by ~100 here)"
    )


class OnlineConfig(BaseModel):
    """Learning while the lab explores (issue 26; thesis 6 names it): the node follows a dataset the explorer is
    writing and trains a model on it again as it grows (services/learner/online_learning.py)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    dataset_dir: str | None = Field(default=None, min_length=1, description="the dataset to follow; unset: off")
    model: Literal["analytic", "hybrid", "B0", "N1", "N2", "ensemble", "hetero", "GP"] = Field(
        default="ensemble", description="what is trained (ensemble: its members' disagreement says where it is unsure)"
    )
    first_after_count: int = Field(default=50, ge=10, le=1_000_000, description="pushes before the first version")
    every_count: int = Field(default=100, ge=1, le=1_000_000, description="new pushes that call for a new version")
    every_s: float = Field(
        default=600.0, gt=0, le=86_400, description="or this long since the last version, if any push is new"
    )
    replace_worse: bool = Field(
        default=False, description="announce a version that validates worse than the announced one (off: kept back)"
    )
    warm_start: bool = Field(
        default=True,
        description="a version of a model with networks (ensemble, N1, N2) starts from the announced one's, in its "
        "normalisation, and trains warm_epochs_ratio of the protocol's epochs (off: from scratch, every epoch)",
    )
    warm_epochs_ratio: float = Field(
        default=0.5, gt=0, le=1, description="a warm-started version's share of the protocol's epochs (at least one)"
    )
    probe_count: int = Field(default=64, ge=1, le=4096, description="fixed protocol pushes the spread is followed on")
    stop_after_versions_count: int = Field(
        default=3,
        ge=0,
        le=1000,
        description="versions in a row without a real improvement that stop learning (0: never)",
    )
    stop_margin_se: float = Field(
        default=1.0,
        ge=0,
        le=100,
        description="a real improvement beats the announced model by this many standard errors",
    )
    nice_increment: int = Field(
        default=10, ge=0, le=19, description="the trainer's lower priority without idle_priority (or SCHED_IDLE)"
    )
    idle_priority: bool = Field(
        default=True,
        description="the trainer runs only on a core nothing else wants (Linux SCHED_IDLE): the lab's pushes come "
        "first (bench explore --online-pushes 600: 0.91x the push rate without learning, 3 versions, the trainer at "
        "work 68 % of the time, 2 cores); off: nice +nice_increment (0.78x; a version every ~110 pushes)",
    )


class LearnerConfig(ServiceConfig):
    models_dir: str = Field(default=DEFAULT_MODELS_DIR, min_length=1, description="model artifacts, one folder each")
    rotation_weight_m_per_rad: float = Field(
        default=0.5, ge=0, le=10, description="w of the SE(2) loss sqrt(dx^2 + dy^2) + w |dyaw|, thesis 3.3.2"
    )
    normalisation: Literal["minmax", "zscore"] = Field(default="minmax", description="thesis 3.3.3: min-max")
    filter_min_movement_m: float = Field(
        default=0.005, ge=0, le=1, description="'filtered' data drops pushes that moved the box less (SE(2)), 3.3.4"
    )
    test_ratio: float = Field(default=0.2, gt=0, lt=0.9, description="held-out test share of a dataset")
    validation_ratio: float = Field(default=0.2, gt=0, lt=0.9, description="validation share of the rest")
    seed: int = Field(default=0, ge=0)
    device: Literal["auto", "cpu", "cuda"] = Field(default="auto", description="auto: CUDA when present")
    scan_period_s: float = Field(default=2.0, gt=0, le=3600, description="how often the node looks for new models")
    protocol: TrainingProtocol = TrainingProtocol()
    search: SearchConfig = SearchConfig()
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    online: OnlineConfig = OnlineConfig()


CONFIG_MODEL = LearnerConfig
