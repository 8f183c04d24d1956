"""Hyper-parameter search of thesis 3.3.4 on Optuna: the space of thesis table 3.2, and the fixes of thesis 5.2.2
(a trial scores the mean of several training runs, plus a penalty for overfitting). Storage: any Optuna storage
URL (a SQLite file by default, PostgreSQL for workers on several machines), created once before any worker
starts (two workers creating a fresh schema at once crash one of them), with heartbeats so a killed worker's
trial is failed and its parameters retried instead of staying RUNNING forever.

Facts behind the choices: ../shared/reference/optuna-postgres-facts.md (schema race, heartbeat, one torch thread
per worker or 14-32x slower)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState
from sqlalchemy.exc import SQLAlchemyError

from services.learner.config import LearnerConfig, SearchConfig
from services.learner.networks import LayerSpec, NetSpec
from services.learner.training import train_net
from services.learner.training_data import TrainingData
from services.runtime.python_process import start_python

ACTIVATIONS = ("linear", "tanh", "relu")


def suggest_spec(trial: optuna.Trial) -> NetSpec:
    """Thesis table 3.2: optimizer, learning rate 0.001 exp(U(-0.5, 0.5)), l2 0.0007 exp(U(-1.3, 1.3)), input
    activation, 1-4 hidden layers of 2^qU(4, 10) units with dropout U(0, 0.5) and an activation each."""
    optimizer = trial.suggest_categorical("optimizer", ["adam", "nadam", "rmsprop"])
    lr = 0.001 * math.exp(trial.suggest_float("learning_rate_log_multiplier", -0.5, 0.5))
    l2 = 0.0007 * math.exp(trial.suggest_float("l2_log_multiplier", -1.3, 1.3))
    input_activation = trial.suggest_categorical("input_activation", list(ACTIVATIONS))
    layers = []
    for i in range(trial.suggest_int("hidden_layers", 1, 4)):
        layers.append(
            LayerSpec(
                units=2 ** trial.suggest_int(f"units_exponent_{i}", 4, 10),
                activation=trial.suggest_categorical(f"activation_{i}", list(ACTIVATIONS)),  # type: ignore[arg-type]
                dropout=trial.suggest_float(f"dropout_{i}", 0.0, 0.5),
            )
        )
    return NetSpec(
        "searched",
        tuple(layers),
        input_activation=input_activation,  # type: ignore[arg-type]
        optimizer=optimizer,  # type: ignore[arg-type]
        learning_rate=lr,
        l2=l2,
    )


def trial_score(validation_m: list[float], train_m: list[float], penalty_ratio: float) -> float:
    """Mean validation SE(2) loss of the runs plus `penalty_ratio` times the gap above the training loss."""
    val = sum(validation_m) / len(validation_m)
    train = sum(train_m) / len(train_m)
    return val + penalty_ratio * max(0.0, val - train)


def make_objective(data: TrainingData, cfg: LearnerConfig, seed: int) -> Callable[[optuna.Trial], float]:
    search = cfg.search

    def objective(trial: optuna.Trial) -> float:
        spec = suggest_spec(trial)
        vals, trains = [], []

        def report(epoch: int, train_m: float, val_m: float) -> None:
            trial.report(val_m, epoch)  # the first run's learning curve: hopeless trials stop early
            if trial.should_prune():
                raise optuna.TrialPruned(f"validation SE(2) {val_m * 1000:.2f} mm after epoch {epoch + 1}")

        def quiet(epoch: int, train_m: float, val_m: float) -> None:
            pass

        for run in range(search.runs_per_trial_count):
            run_seed = seed + 1000 * trial.number + run
            result = train_net(spec, data.split, cfg, run_seed, data.ref, on_epoch=report if run == 0 else quiet,
                               protocol=search.protocol)  # fmt: skip
            vals.append(result.validation_losses[-1])
            trains.append(result.final_train_m)
        trial.set_user_attr("validation_se2_m", vals)
        trial.set_user_attr("train_se2_m", trains)
        trial.set_user_attr("spec", spec.as_dict())
        return trial_score(vals, trains, search.overfit_penalty_ratio)

    return objective


def storage_for(search: SearchConfig) -> RDBStorage:
    """The study storage with heartbeats; a SQLite file's folder is made first. ValueError naming the URL when it
    is not a storage (unknown scheme, no such database, server unreachable)."""
    url = search.storage
    if url.startswith("sqlite:///"):
        Path(url.removeprefix("sqlite:///")).expanduser().parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():  # heartbeats are 'experimental' in Optuna 5.1, and what this search relies on
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            return RDBStorage(
                url,
                engine_kwargs={"pool_pre_ping": True} if not url.startswith("sqlite") else None,
                heartbeat_interval=max(1, round(search.heartbeat_interval_s)),
                grace_period=max(1, round(search.grace_period_s)),
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1),
            )
        except (SQLAlchemyError, ImportError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"search storage {url!r}: {first}") from None


def create_study(search: SearchConfig, name: str, seed: int) -> optuna.Study:
    """Create (or open) the study once, before any worker: this also creates the schema of a fresh database."""
    return optuna.create_study(
        study_name=name,
        storage=storage_for(search),
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed),
        pruner=make_pruner(search),
        load_if_exists=True,
    )


#: the study's user attribute holding what it was searched on (`TrainingData.split_signature`)
SIGNATURE_ATTR = "data_signature"


def check_signature(study: optuna.Study, signature: dict[str, Any]) -> None:
    """Record the data and split a study searches on; refuse to go on (or to be used) with other data."""
    recorded = study.user_attrs.get(SIGNATURE_ATTR)
    if recorded is None:
        if study.get_trials(deepcopy=False):
            raise ValueError(
                f"study {study.study_name!r} records no data signature (made before studies did): its trials "
                "cannot be matched to a dataset and split; search anew under another name"
            )
        study.set_user_attr(SIGNATURE_ATTR, signature)
        return
    differ = sorted(k for k in set(recorded) | set(signature) if recorded.get(k) != signature.get(k))
    if differ:
        shown = ", ".join(f"{k}: study {recorded.get(k)!r}, here {signature.get(k)!r}" for k in differ)
        raise ValueError(f"study {study.study_name!r} was searched on other data or another split ({shown})")


def make_pruner(search: SearchConfig) -> optuna.pruners.BasePruner:
    """Median pruning on the first run's validation curve (after `prune_after_epochs`), once `prune_startup_trials`
    trials have finished: a trial far behind the median stops early instead of costing three full runs."""
    if search.prune_startup_trials_count < 0:
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(
        n_startup_trials=search.prune_startup_trials_count, n_warmup_steps=search.prune_after_epochs_count
    )


def worker_shares(trials: int, workers: int) -> list[int]:
    return [trials // workers + (1 if i < trials % workers else 0) for i in range(workers)]


@dataclass(frozen=True)
class SearchJob:
    """What a worker process needs (written as JSON for `python -m services.learner.search_worker`)."""

    learner: dict[str, Any]
    datasets: tuple[str, ...]
    filtered: bool
    study: str
    trials: int
    seed: int

    def write(self, path: Path) -> Path:
        path.write_text(json.dumps(self.__dict__, indent=2))
        return path

    @classmethod
    def read(cls, path: Path) -> SearchJob:
        raw = json.loads(path.read_text())
        raw["datasets"] = tuple(raw["datasets"])
        return cls(**raw)


def start_workers(job_paths: list[Path], log_dir: Path) -> list[subprocess.Popen[bytes]]:
    """One process per job, one torch thread each (two processes with default threads ran 14-32x slower)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = []
    for i, path in enumerate(job_paths):
        log = (log_dir / f"worker-{i}.log").open("wb")
        procs.append(start_python("services.learner.search_worker", str(path), stdout=log, env=env, with_parent=False))
        log.close()
    return procs


def sweep_stale(study: optuna.Study, search: SearchConfig, deadline_s: float) -> int:
    """Fail trials whose worker died; returns how many are left RUNNING. Waits (bounded by `deadline_s`) for the
    grace period of the newest heartbeat to pass. Two kinds of dead trial: a stale heartbeat (Optuna's check), and
    none at all: a worker killed in the trial's first heartbeat interval never wrote one, and Optuna's check skips
    such trials for ever; one that started more than grace + interval ago is dead (a live worker beats within
    the interval)."""
    end = time.monotonic() + deadline_s
    while True:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
        for trial_id in _dead_without_heartbeat(study, search.grace_period_s + search.heartbeat_interval_s):
            study._storage.set_trial_state_values(trial_id, state=TrialState.FAIL)
        running = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]
        if not running or time.monotonic() > end:
            return len(running)
        time.sleep(min(1.0, search.heartbeat_interval_s))


def _dead_without_heartbeat(study: optuna.Study, older_than_s: float) -> list[int]:
    """Ids of RUNNING trials that started more than `older_than_s` ago and have no heartbeat row."""
    from optuna.storages._rdb import models  # the heartbeat table: no public reader in Optuna 5.1

    storage = getattr(study._storage, "_backend", study._storage)  # the RDBStorage behind Optuna's cache
    if not isinstance(storage, RDBStorage):
        return []
    now = datetime.now()
    old = [t._trial_id for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
           if t.datetime_start is not None and (now - t.datetime_start).total_seconds() > older_than_s]  # fmt: skip
    if not old:
        return []
    session = storage.scoped_session()
    try:
        beating = {
            row.trial_id
            for row in session.query(models.TrialHeartbeatModel).filter(models.TrialHeartbeatModel.trial_id.in_(old))
        }
    finally:
        session.close()
    return [t for t in old if t not in beating]
