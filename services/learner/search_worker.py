"""One search worker process: `python -m services.learner.search_worker JOB.json` (started by `pushlab search`).
It opens the study the parent created and runs its share of the trials with one torch thread."""

from __future__ import annotations

import sys
from pathlib import Path

import optuna
import torch

from services.learner.config import LearnerConfig
from services.learner.search import SearchJob, make_objective, make_pruner, storage_for
from services.learner.training_data import load_training_data


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m services.learner.search_worker JOB.json", file=sys.stderr)
        return 2
    job = SearchJob.read(Path(args[0]))
    torch.set_num_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    cfg = LearnerConfig.model_validate(job.learner)
    data = load_training_data([Path(d) for d in job.datasets], cfg, job.filtered)
    study = optuna.load_study(
        study_name=job.study,
        storage=storage_for(cfg.search),
        sampler=optuna.samplers.TPESampler(seed=job.seed),
        pruner=make_pruner(cfg.search),
    )
    study.optimize(make_objective(data, cfg, cfg.seed), n_trials=job.trials, gc_after_trial=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
