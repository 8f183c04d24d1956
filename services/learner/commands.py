"""The learner's commands: `pushlab train` (models into artifacts, with their test errors), `pushlab search` (the
thesis 3.3.4 search on Optuna with worker processes), `pushlab report models` (thesis figure 5.7 and more) and
`pushlab bench predict` (the planner's predictor against a bare forward pass)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.learner.config import LearnerConfig
from services.runtime.commands import Command, print_error, whole_number
from services.runtime.goal_line import Limit, goal_argument, goal_of


def learner_config(path: str) -> LearnerConfig:
    lab = load_lab_config(path)
    cfg = lab.services.get("learner")
    return cfg if isinstance(cfg, LearnerConfig) else LearnerConfig()


def progress_bar(console: Console) -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    )


def common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("datasets", nargs="+", help="push dataset folder(s)")
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--filtered", action="store_true", help="drop failed attempts (SE(2) movement < 0.005, 3.3.4)")


def _train_arguments(p: argparse.ArgumentParser) -> None:
    common_arguments(p)
    p.add_argument(
        "--models",
        default="analytic,hybrid,B0,N1,N2",
        help="comma-separated: analytic, hybrid, B0, N1, N2, and with uncertainty ensemble, hetero, GP",
    )
    p.add_argument("--out", default=None, help="models folder (default: the learner's models_dir)")
    p.add_argument("--seed", type=whole_number(0, 2**31), default=0)
    p.add_argument(
        "--pose", action="store_true", help="the box's pose on the table as input too (every model but analytic)"
    )


def _train(args: argparse.Namespace, console: Console) -> int:
    import torch

    from services.learner.calibration import calibration_of
    from services.learner.evaluation import evaluate, no_motion_errors
    from services.learner.features import FeatureError
    from services.learner.model_runs import ALL_MODEL_NAMES, progress_steps, save_model, train_model
    from services.learner.training_data import load_training_data

    torch.set_num_threads(1)
    cfg = learner_config(args.config)
    names = [n.strip() for n in args.models.split(",") if n.strip()]
    unknown = [n for n in names if n not in ALL_MODEL_NAMES]
    if unknown or not names:
        print_error(console, f"unknown model(s) {unknown}; known: {', '.join(ALL_MODEL_NAMES)}", "train")
        return 2
    if args.pose and "analytic" in names:
        print_error(console, "--pose: the analytic model takes no pose input (physics of the push alone)", "train")
        return 2
    try:
        data = load_training_data([Path(d) for d in args.datasets], cfg, args.filtered)
        data = data.with_pose() if args.pose else data
    except (FeatureError, ValueError, OSError) as exc:
        print_error(console, str(exc), "train")
        return 2
    from protocols.push_predictor import PushPredictor

    s = data.split
    kept = f"filtered: {data.dropped_count} dropped" if data.filtered else "unfiltered"
    console.print(
        f"{data.ref.rows} samples ({kept}): {len(s.train)} training, {len(s.validation)} validation, {len(s.test)} test"
    )
    out = Path(args.out or cfg.models_dir)
    table = Table(title="test-set errors", title_justify="left")
    for col in ("model", "translation cm", "rotation rad", "SE(2) m", "NLL", "% in 68/95 joint", "seconds", "artifact"):
        table.add_column(col, justify="left" if col in ("model", "artifact") else "right")
    none = no_motion_errors(s.test, cfg.rotation_weight_m_per_rad)
    table.add_row("no motion", f"{none.translation_cm:.3f}", f"{none.rotation_rad:.4f}", f"{none.se2_m:.4f}", "", "",
                  "", "")  # fmt: skip
    with progress_bar(console) as progress:
        for name in names:
            task = progress.add_task(f"training {name}", total=progress_steps(name, cfg))

            def on_epoch(epoch: int, train_m: float, val_m: float, task: TaskID = task) -> None:
                progress.update(task, completed=epoch + 1)

            trained = train_model(name, data, cfg, args.seed, on_epoch=on_epoch)
            progress.update(task, completed=progress.tasks[task].total)
            predictor = PushPredictor(trained.artifact)
            err = evaluate(predictor, s.test, cfg.rotation_weight_m_per_rad)
            metrics = {f"test_{k}": v for k, v in err.as_dict().items()}
            nll = inside = ""
            if predictor.has_uncertainty:
                mean, cov = predictor.predict_distribution(s.test.x)
                cal = calibration_of(mean, cov, s.test.y, cfg.rotation_weight_m_per_rad, predictor.tail_dof)
                joint = cal.coverage["joint"]
                metrics |= {
                    "test_nll": cal.nll,
                    "test_inside_68_joint": joint[0.68],
                    "test_inside_95_joint": joint[0.95],
                }
                nll, inside = f"{cal.nll:.2f}", f"{joint[0.68] * 100:.0f} / {joint[0.95] * 100:.0f}"
            folder = save_model(trained, out, metrics)
            table.add_row(
                name, f"{err.translation_cm:.3f}", f"{err.rotation_rad:.4f}", f"{err.se2_m:.4f}", nll, inside,
                f"{trained.seconds:.1f}", str(folder),
            )  # fmt: skip
    console.print(table)
    return 0


def _search_arguments(p: argparse.ArgumentParser) -> None:
    common_arguments(p)
    p.add_argument("--trials", type=whole_number(1, 100_000), default=None, help="default: search.trials_count")
    p.add_argument("--workers", type=whole_number(1, 256), default=None, help="default: search.workers_count")
    p.add_argument("--storage", default=None, help="Optuna storage URL (default: search.storage, a SQLite file)")
    p.add_argument("--study", default=None, help="study name (default: from the data and the filter)")
    p.add_argument("--out", default=None, help="models folder for the winner (default: the learner's models_dir)")


def _search(args: argparse.Namespace, console: Console) -> int:
    from services.learner.search_run import run_search

    cfg = learner_config(args.config)
    given = {"trials_count": args.trials, "workers_count": args.workers, "storage": args.storage}
    search = cfg.search.model_copy(update={k: v for k, v in given.items() if v is not None})
    cfg = cfg.model_copy(update={"search": search})
    try:
        return run_search([Path(d) for d in args.datasets], cfg, args.filtered, args.study, args.out, console)
    except ValueError as exc:
        print_error(console, str(exc), "search")
        return 2


PREDICT_LIMITS = (Limit("ratio", "predictor >= {limit}x the fastest bare forward pass", 0.5, at_most=False),)


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", nargs="?", default=None, help="a model artifact folder (default: an N2 of random weights)")
    p.add_argument("--batch", type=whole_number(1, 1_000_000), default=1000)
    goal_argument(p, PREDICT_LIMITS)


def _bench(args: argparse.Namespace, console: Console) -> int:
    from protocols.model_artifact import ArtifactFormatError
    from services.learner.predict_bench import run_predict_bench

    try:
        goal = goal_of(args, PREDICT_LIMITS)
        return run_predict_bench(Path(args.model) if args.model else None, args.batch, console, goal)
    except ArtifactFormatError as exc:
        print_error(console, str(exc), "bench predict")
        return 2


COMMANDS = (
    Command("train", "train push models (analytic, hybrid, B0, N1, N2; ensemble, hetero, GP) into artifacts", _train,
            _train_arguments),
    Command("search", "hyper-parameter search of thesis 3.3.4 (Optuna, worker processes)", _search, _search_arguments),
    Command("predict", "the planner's predictor vs a bare forward pass of the same weights", _bench, _bench_arguments,
            group="bench"),
)  # fmt: skip
