"""Train a model by its name (analytic, hybrid, B0, N1, N2, ensemble, hetero, GP, or a searched spec) on training
data; write it as an artifact. The one place the commands and the report pick a trainer."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from protocols import model_artifact as ma
from services.learner.analytic_fit import fit_analytic, fit_hybrid
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.networks import N1, N2, NetSpec
from services.learner.probabilistic import fit_sparse_gp, train_ensemble, train_heteroscedastic
from services.learner.training import TrainedModel, fit_b0, train_net
from services.learner.training_data import TrainingData

MODEL_NAMES = ("analytic", "hybrid", "B0", "N1", "N2")
#: models with uncertainty (services/learner/probabilistic.py): a mean and a covariance per push
PROBABILISTIC_NAMES = ("ensemble", "hetero", "GP")
ALL_MODEL_NAMES = MODEL_NAMES + PROBABILISTIC_NAMES
NETS = {"N1": N1, "N2": N2}
#: the kinds a version can start from the one before (their networks): the others are fitted from scratch each time
WARM_START_KINDS = ("ensemble", "N1", "N2")


def progress_steps(name: str, cfg: LearnerConfig) -> int:
    """How many on_epoch calls training `name` makes (a progress bar's total); 1 for a one-shot fit."""
    if name in ("N1", "N2", "hetero"):
        return cfg.protocol.epochs_count
    if name == "ensemble":
        return cfg.protocol.epochs_count * cfg.uncertainty.ensemble_members_count
    return 3 if name == "GP" else 1


def train_model(
    name: str,
    data: TrainingData,
    cfg: LearnerConfig,
    seed: int,
    spec: NetSpec | None = None,
    on_epoch: Callable[[int, float, float], None] = lambda e, t, v: None,
    init: ma.ModelArtifact | None = None,
    protocol: TrainingProtocol | None = None,
) -> TrainedModel:
    """Train model `name` on `data`'s split. `init` (a warm start: the kinds in WARM_START_KINDS) starts it from
    that model's networks, `protocol` trains it other than the configured protocol (both: the networks only).
    Raises ValueError for an unknown name, an `init` of another kind or shape, or an `init` for a kind without
    networks to start from."""
    if (init is not None or protocol is not None) and name not in WARM_START_KINDS and spec is None:
        raise ValueError(
            f"model {name} has no networks to start from or train longer: {', '.join(WARM_START_KINDS)} do"
        )
    suffix = ("f" if data.filtered else "u") + ("p" if data.takes_pose else "")
    model_id = f"{name}-{data.ref.sha256[:8]}{suffix}-s{seed}"
    if name == "analytic":
        return fit_analytic(data.split.train, data.footprint, cfg.rotation_weight_m_per_rad, data.ref, seed, model_id)
    if name == "hybrid":
        return fit_hybrid(data.split.train, data.footprint, cfg.rotation_weight_m_per_rad, data.ref, seed, model_id)
    if name == "B0":
        return fit_b0(data.split, cfg, seed, data.ref, model_id)
    if name == "ensemble":
        members = cfg.uncertainty.ensemble_members_count
        return train_ensemble(data.split, cfg, seed, data.ref, model_id, members=members, on_epoch=on_epoch, init=init,
                              protocol=protocol)  # fmt: skip
    if name == "hetero":
        return train_heteroscedastic(data.split, cfg, seed, data.ref, model_id, on_epoch=on_epoch)
    if name == "GP":
        u = cfg.uncertainty
        return fit_sparse_gp(data.split, cfg, seed, data.ref, model_id, u.gp_inducing_count, u.gp_iterations_count,
                             on_epoch=on_epoch)  # fmt: skip
    net = spec if spec is not None else NETS.get(name)
    if net is None:
        raise ValueError(f"unknown model {name!r} (known: {', '.join(ALL_MODEL_NAMES)}, or a searched spec)")
    return train_net(net, data.split, cfg, seed, data.ref, model_id, on_epoch, protocol=protocol, init=init)


def save_model(trained: TrainedModel, models_dir: Path, metrics: dict[str, float]) -> Path:
    m = trained.artifact.manifest.model_copy(update={"metrics": metrics})
    return ma.write_artifact(models_dir / m.model_id, m, trained.artifact.weights)
