"""The hyper-parameter search with real worker processes on a shared storage: a SQLite file and a throwaway
PostgreSQL cluster on loopback. No trial is lost or run twice, the trial numbers are 0..N-1, and a worker killed
with SIGKILL in the middle of a trial leaves no trial RUNNING: the survivors' heartbeat check fails it and runs
its parameters again."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState
from rich.console import Console

from services.learner.config import LearnerConfig, SearchConfig, TrainingProtocol
from services.learner.search import SearchJob, create_study, storage_for, sweep_stale
from services.learner.search_run import run_search
from tests.helpers import needs
from tests.postgres_cluster import postgres_cluster, unavailable_reason

FIXTURE = Path(__file__).parents[2] / "datasets" / "fixtures" / "protocol2-400"
TINY = TrainingProtocol(epochs_count=2, train_steps_count=20)


def _config(storage: str, tmp_path: Path, trials: int, protocol: TrainingProtocol = TINY) -> LearnerConfig:
    return LearnerConfig(
        models_dir=str(tmp_path / "models"),
        protocol=TrainingProtocol(epochs_count=2, train_steps_count=30),  # the winner's retraining: short too
        search=SearchConfig(
            trials_count=trials, workers_count=2, storage=storage, runs_per_trial_count=2, protocol=protocol,
            heartbeat_interval_s=1, grace_period_s=3, prune_startup_trials_count=-1,
        ),
    )  # fmt: skip


def _check_study(storage: str, cfg: LearnerConfig, trials: int) -> list[optuna.trial.FrozenTrial]:
    summaries = optuna.get_all_study_summaries(storage_for(cfg.search))
    assert len(summaries) == 1
    study = optuna.load_study(study_name=summaries[0].study_name, storage=storage_for(cfg.search))
    found = study.get_trials(deepcopy=False)
    assert sorted(t.number for t in found) == list(range(trials))  # none lost, none twice
    assert all(t.state == TrialState.COMPLETE for t in found), [t.state for t in found]
    assert all(len(t.user_attrs["validation_se2_m"]) == 2 for t in found)  # the mean of two runs
    return found


def test_two_workers_share_a_sqlite_study(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'search.sqlite3'}"
    cfg = _config(storage, tmp_path, trials=6)
    assert run_search([FIXTURE], cfg, False, None, None, Console(width=120)) == 0
    _check_study(storage, cfg, 6)
    assert len(list((tmp_path / "models").iterdir())) == 1  # the winner, trained again


def test_two_workers_share_a_postgresql_study_and_a_killed_worker_leaves_no_trial_running(tmp_path: Path) -> None:
    needs(unavailable_reason())
    with postgres_cluster() as url:
        cfg = _config(url, tmp_path, trials=6)
        assert run_search([FIXTURE], cfg, True, "shared", None, Console(width=120)) == 0
        _check_study(url, cfg, 6)

        # a worker whose trials take long, killed with SIGKILL while a trial runs
        slow = _config(url, tmp_path, trials=4, protocol=TrainingProtocol(epochs_count=200, train_steps_count=200))
        create_study(slow.search, "killed", seed=0)
        job = SearchJob(slow.model_dump(mode="json"), (str(FIXTURE),), False, "killed", 4, seed=1)
        path = job.write(tmp_path / "job.json")
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        cmd = [sys.executable, "-m", "services.learner.search_worker", str(path)]
        victim = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        study = optuna.load_study(study_name="killed", storage=storage_for(slow.search))
        deadline = time.monotonic() + 180  # a bound, not a wait: a loaded machine starts a worker slowly

        def running() -> list[optuna.trial.FrozenTrial]:
            return [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]

        while not running() or (datetime.now() - running()[0].datetime_start).total_seconds() < 2.5:
            # running past its first heartbeats (interval 1 s) and its parameter draws
            assert time.monotonic() < deadline and victim.poll() is None, "the worker never got into a trial"
            time.sleep(0.2)
        victim.send_signal(signal.SIGKILL)
        victim.wait(10)
        killed = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]
        assert len(killed) == 1
        # a surviving worker (short trials) starts after the grace period: its heartbeat check fails the dead trial
        time.sleep(slow.search.grace_period_s + 1)
        quick = _config(url, tmp_path, trials=1)
        job = SearchJob(quick.model_dump(mode="json"), (str(FIXTURE),), False, "killed", 1, seed=2)
        survivor = subprocess.run([sys.executable, "-m", "services.learner.search_worker", str(job.write(path))],
                                  env=env, capture_output=True, timeout=120)  # fmt: skip
        assert survivor.returncode == 0, survivor.stderr.decode()[-2000:]
        assert sweep_stale(study, quick.search, deadline_s=10) == 0
        trials = {t.number: t for t in study.get_trials(deepcopy=False)}
        assert trials[killed[0].number].state == TrialState.FAIL
        assert not [t for t in trials.values() if t.state == TrialState.RUNNING]
        retried = [t for t in trials.values() if t.system_attrs.get("failed_trial") == killed[0].number]
        dead = trials[killed[0].number]
        assert retried and dead.params.items() <= retried[0].params.items()  # its parameters ran again


def test_the_sweep_fails_a_trial_whose_worker_died_before_its_first_heartbeat(tmp_path: Path) -> None:
    cfg = _config(f"sqlite:///{tmp_path / 's.sqlite3'}", tmp_path, trials=1)
    study = create_study(cfg.search, "early", seed=0)
    with pytest.warns(UserWarning, match="Heartbeat"):  # Optuna: heartbeats are for optimize(); here that is the point
        orphan = study.ask()  # RUNNING with no heartbeat ever: what a worker killed at once leaves
    left = sweep_stale(study, cfg.search, deadline_s=cfg.search.grace_period_s + cfg.search.heartbeat_interval_s + 5)
    assert left == 0
    assert study.get_trials(deepcopy=False)[orphan.number].state == TrialState.FAIL
