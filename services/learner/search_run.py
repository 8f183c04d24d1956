"""`pushlab search`: create the study once (schema and study), start the worker processes, show the trials as
they finish, sweep trials of dead workers, then train the winner on the full thesis protocol into an artifact."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import optuna
from optuna.trial import TrialState
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.model_runs import save_model, train_model
from services.learner.networks import NetSpec
from services.learner.search import (
    SearchJob,
    check_signature,
    create_study,
    start_workers,
    sweep_stale,
    worker_shares,
)
from services.learner.training_data import load_training_data

POLL_S = 1.0
WORKER_EXIT_TIMEOUT_S = 30.0


def study_name(data_sha256: str, filtered: bool) -> str:
    return f"pushnet-{data_sha256[:12]}-{'filtered' if filtered else 'unfiltered'}"


def run_search(
    datasets: list[Path], cfg: LearnerConfig, filtered: bool, study: str | None, out: str | None, console: Console
) -> int:
    import torch

    from protocols.push_predictor import PushPredictor

    torch.set_num_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    data = load_training_data(datasets, cfg, filtered)
    search = cfg.search
    name = study or study_name(data.ref.sha256, filtered)
    created = create_study(search, name, cfg.seed)  # the schema and the study, before any worker
    check_signature(created, data.split_signature(cfg))
    before = len(created.get_trials(deepcopy=False))
    shares = [n for n in worker_shares(search.trials_count, search.workers_count) if n > 0]
    console.print(
        f"study {name} in {search.storage}: {search.trials_count} trials on {len(shares)} worker(s), "
        f"{search.runs_per_trial_count} training runs each ({search.protocol.epochs_count} x "
        f"{search.protocol.train_steps_count} steps); {len(data.split.train)} training pushes"
    )
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="pushlab-search-") as tmp:
        jobs = [
            SearchJob(
                cfg.model_dump(mode="json"), tuple(str(d) for d in datasets), filtered, name, n, cfg.seed + 1 + i
            ).write(Path(tmp) / f"job-{i}.json")
            for i, n in enumerate(shares)
        ]
        procs = start_workers(jobs, Path(tmp))
        try:
            with Progress(
                TextColumn("[bold]search[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[best]}"),
                TimeElapsedColumn(), console=console,
            ) as progress:  # fmt: skip
                task = progress.add_task("trials", total=search.trials_count, best="")
                while any(p.poll() is None for p in procs):
                    done = [t for t in created.get_trials(deepcopy=False)[before:] if t.state.is_finished()]
                    best = min((t.value for t in done if t.state == TrialState.COMPLETE and t.value is not None),
                               default=None)  # fmt: skip
                    progress.update(
                        task, completed=len(done), best=f"best {best * 1000:.2f} mm" if best is not None else ""
                    )
                    time.sleep(POLL_S)
        finally:
            for p in procs:
                if p.poll() is None:
                    p.terminate()
                    p.wait(WORKER_EXIT_TIMEOUT_S)
        failed_workers = [i for i, p in enumerate(procs) if p.returncode != 0]
        for i in failed_workers:
            log = (Path(tmp) / f"worker-{i}.log").read_text()[-2000:]
            console.print(f"[red]worker {i} exited with {procs[i].returncode}[/]: {log}")
    left = sweep_stale(created, search, deadline_s=search.grace_period_s + 5)
    trials = created.get_trials(deepcopy=False)[before:]
    states = {s.name: sum(1 for t in trials if t.state == s) for s in TrialState}
    console.print(
        f"{len(trials)} trials in {time.monotonic() - started:.0f} s: "
        + ", ".join(f"{k.lower()} {v}" for k, v in states.items() if v)
        + (f"; [red]{left} still RUNNING[/]" if left else "")
    )
    complete = [t for t in created.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not complete:
        console.print("[red]no trial completed[/]")
        return 1
    winner = min(complete, key=lambda t: t.value if t.value is not None else float("inf"))
    score = float(winner.value or 0.0)
    spec = NetSpec.from_dict(winner.user_attrs["spec"])
    console.print(f"winner: trial {winner.number}, score {score * 1000:.2f} mm: {spec}")
    trained = train_model("searched", data, cfg, cfg.seed, spec=spec)
    err = evaluate(PushPredictor(trained.artifact), data.split.test, cfg.rotation_weight_m_per_rad)
    metrics = {f"test_{k}": v for k, v in err.as_dict().items()} | {"search_score_m": score}
    folder = save_model(trained, Path(out or cfg.models_dir), metrics)
    console.print(f"winner trained on the thesis protocol: test SE(2) {err.se2_m * 1000:.2f} mm -> {folder}")
    return 0 if not failed_workers and not left else 1
