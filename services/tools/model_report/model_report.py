"""`pushlab report models`: thesis figure 5.7 (test errors of each model, mean and spread of many training runs,
filtered and unfiltered), a learning curve with the noise floor, the feature maps of thesis figures 5.4-5.6 from
the data with a model's predictions beside them, and a summary with the learner issue's goals."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from lab_config import LabConfig
from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig, TrainingProtocol, UncertaintyConfig
from services.learner.features import FeatureError, PushData
from services.learner.model_runs import MODEL_NAMES, PROBABILISTIC_NAMES, train_model
from services.learner.networks import NetSpec
from services.learner.training_data import TrainingData, load_training_data
from services.runtime.goal_line import Goal as GoalLine
from services.tools.model_report.model_study import (
    Candidate,
    CurvePoint,
    ModelRuns,
    best_on_validation,
    comparison_of,
    comparison_tasks,
    curve_of,
    curve_sizes,
    curve_tasks,
    judge_goals,
    run_tasks,
)
from services.tools.model_report.noise_floor import NoiseFloor, measure_noise_floor
from services.tools.model_report.pose_part import (
    POSE_NAMES,
    QUICK_POSE_NAMES,
    judge_pose,
    pose_figure,
    pose_steps,
    pose_summary,
    print_pose,
    study_pose,
)
from services.tools.model_report.transfer_part import (
    TARGET_TEST_COUNT,
    TRANSFER_RUNS,
    judge_transfer,
    load_target,
    print_transfer,
    study_transfer,
    transfer_figure,
    transfer_steps,
)
from services.tools.model_report.uncertainty_part import (
    ProbabilisticModel,
    judge_uncertainty,
    reliability_figure,
    repeat_spread_figure,
    study_uncertainty,
    summary_of,
)

QUICK_PROTOCOL = TrainingProtocol(epochs_count=4, train_steps_count=100)
QUICK_UNCERTAINTY = UncertaintyConfig(ensemble_members_count=2, gp_inducing_count=32, gp_iterations_count=20)
FLOOR_PUSHES = 10
CURVE_RUNS_MAX = 5
COLOURS = {
    "analytic": "tab:gray",
    "hybrid": "tab:purple",
    "B0": "tab:orange",
    "N1": "tab:blue",
    "N2": "tab:green",
    "searched": "tab:red",
}


def _searched_spec(study: str | None, cfg: LearnerConfig, data: dict[bool, TrainingData]) -> NetSpec | None:
    """The winner of a search study, if the study was searched on this report's data and split (its data hash,
    filter, split seed, ratios and sizes); else ValueError naming what differs."""
    if study is None:
        return None
    import optuna

    from services.learner.search import SIGNATURE_ATTR, check_signature, storage_for

    loaded = optuna.load_study(study_name=study, storage=storage_for(cfg.search))
    recorded = loaded.user_attrs.get(SIGNATURE_ATTR)
    if not isinstance(recorded, dict):
        raise ValueError(f"study {study!r} records no data signature: it cannot be matched to this data; search anew")
    check_signature(loaded, data[bool(recorded.get("filtered"))].split_signature(cfg))
    return NetSpec.from_dict(loaded.best_trial.user_attrs["spec"])


@dataclass(frozen=True)
class TransferRequest:
    """`--transfer`: another object's dataset and how many draws of its pushes per size."""

    target: Path
    runs: int = TRANSFER_RUNS
    test_count: int = TARGET_TEST_COUNT


def write_model_report(
    datasets: list[Path], cfg: LearnerConfig, runs: int, out: Path, quick: bool, study: str | None,
    floor_repeats: int, lab: LabConfig, console: Console, goal: GoalLine, workers: int = 2,
    transfer: TransferRequest | None = None,
) -> int:  # fmt: skip
    """The report; exit code 1 when a goal of `goal` (REPORT_LIMITS) is not met, 2 on data it cannot use."""
    import torch

    torch.set_num_threads(1)
    if quick:
        cfg = cfg.model_copy(update={"protocol": QUICK_PROTOCOL, "uncertainty": QUICK_UNCERTAINTY})
    try:
        data = {f: load_training_data(datasets, cfg, filtered=f) for f in (False, True)}
        searched = _searched_spec(study, cfg, data)
        target = (
            None if transfer is None else load_target(data[False], transfer.target, cfg, test_count=transfer.test_count)
        )
    except (FeatureError, ValueError, OSError, KeyError) as exc:
        console.print(f"[red]report models:[/] {exc}")
        return 2
    transfer_runs = transfer.runs if transfer is not None else 0
    out.mkdir(parents=True, exist_ok=True)
    names = list(MODEL_NAMES)
    curve_runs = min(runs, CURVE_RUNS_MAX)
    n_models = len(names) + (searched is not None)
    sizes = curve_sizes(len(data[False].split.train))
    floor_pushes = 2 if quick else FLOOR_PUSHES
    total = 2 * n_models * runs + len(sizes) * len(names) * curve_runs + (floor_pushes * 2 * floor_repeats)
    pose_names = QUICK_POSE_NAMES if quick else POSE_NAMES
    total += 1 + len(PROBABILISTIC_NAMES) + pose_steps(pose_names) + (transfer_steps(transfer.runs) if transfer else 0)
    console.print(
        f"{len(data[False].split.train)} training / {len(data[False].split.test)} test pushes (unfiltered; filtered "
        f"drops {data[True].dropped_count}); {runs} run(s) per model, protocol {cfg.protocol.epochs_count} x "
        f"{cfg.protocol.train_steps_count} steps; learning curve {sizes}; noise floor {floor_pushes} pushes x "
        f"{floor_repeats} repeats"
    )
    tasks = comparison_tasks(names, runs, searched is not None) + curve_tasks(names, len(data[False].split.train),
                                                                               curve_runs)  # fmt: skip
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    ) as progress:
        task = progress.add_task("report models", total=total)

        def advance() -> None:
            progress.advance(task)

        outcomes = run_tasks(tasks, [str(d) for d in datasets], cfg, searched, workers, advance)
        comparison, curve = comparison_of(outcomes), curve_of(outcomes)
        floor = None
        if floor_repeats >= 2:
            w = cfg.rotation_weight_m_per_rad
            floor = measure_noise_floor(lab, floor_pushes, floor_repeats, rotation_weight=w, progress=advance)
        best = best_on_validation([r for r in comparison if not r.filtered])
        map_model = train_model(best.name, data[False], cfg, 0, spec=searched if best.name == "searched" else None)
        probabilistic = study_uncertainty(data[False], cfg, best.name, map_model, advance, floor)
        pose = study_pose(data[False], cfg, advance, pose_names)
        moved = None if target is None else study_transfer(data[False], target, cfg, transfer_runs, advance=advance)
    figures = [
        _errors_figure(comparison, floor, out / "model_errors.png"),
        _curve_figure(curve, floor, out / "learning_curve.png"),
        _validation_figure(comparison, out / "validation_curves.png"),
        *_feature_maps(data[False], PushPredictor(map_model.artifact), best.name, out),
        reliability_figure(probabilistic, out / "reliability.png"),
        pose_figure(pose, out / "pose_inputs.png"),
    ]
    if floor is not None:
        figures.append(repeat_spread_figure(probabilistic, floor, out / "repeat_spread.png"))
    if moved is not None:
        figures.append(transfer_figure(moved, out / "transfer.png"))
    others = tuple(Candidate(m.name, m.validation_se2_m, m.test.se2_m) for m in probabilistic
                   if not m.name.endswith("+const"))  # fmt: skip
    judge_goals(comparison, curve, floor.recorded_any_start.se2_m if floor else None, goal, others)
    judge_uncertainty(probabilistic, best.mean("se2_m"), goal)
    judge_pose(pose, goal)
    if moved is not None:
        judge_transfer(moved, goal)
    line = goal.line(goal.text())
    _print_uncertainty(probabilistic, console)
    print_pose(pose, console)
    if moved is not None:
        print_transfer(moved, console)
    parts = {"uncertainty": summary_of(probabilistic, floor), "pose": pose_summary(pose),
             "transfer": moved.summary() if moved is not None else None}  # fmt: skip
    _summary(comparison, curve, floor, best, line, figures, cfg, out, console, parts)
    console.print(line, soft_wrap=True)
    return goal.exit_code


def _errors_figure(comparison: list[ModelRuns], floor: NoiseFloor | None, path: Path) -> Path:
    """Thesis figure 5.7: test errors per model (bars: mean of the runs, whiskers: their standard deviation)."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    names = list(dict.fromkeys(r.name for r in comparison))
    x = np.arange(len(names))
    for ax, (what, label, scale) in zip(
        axes, (("translation_cm", "translation error (cm)", 1.0), ("rotation_rad", "rotation error (rad)", 1.0),
               ("se2_m", "SE(2) error (mm)", 1000.0)), strict=True,
    ):  # fmt: skip
        for k, filtered in enumerate((False, True)):
            rows = {r.name: r for r in comparison if r.filtered == filtered}
            means = [rows[n].mean(what) * scale for n in names]
            stds = [rows[n].std(what) * scale for n in names]
            ax.bar(
                x + (k - 0.5) * 0.38,
                means,
                0.38,
                yerr=stds,
                capsize=3,
                label="filtered" if filtered else "unfiltered",
                color="tab:cyan" if filtered else "tab:blue",
            )
        if floor is not None:
            value = {"translation_cm": floor.recorded.translation_cm, "rotation_rad": floor.recorded.rotation_rad,
                     "se2_m": floor.recorded.se2_m * 1000}[what]  # fmt: skip
            any_value = {"translation_cm": floor.recorded_any_start.translation_cm,
                         "rotation_rad": floor.recorded_any_start.rotation_rad,
                         "se2_m": floor.recorded_any_start.se2_m * 1000}[what]  # fmt: skip
            ax.axhline(value, color="k", ls="--", lw=1, label="noise floor, same start")
            ax.axhline(any_value, color="k", ls=":", lw=1, label="noise floor, any start")
        ax.set_xticks(x, names)
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    runs = len(comparison[0].errors)
    fig.suptitle(f"test-set errors, mean and standard deviation of {runs} training run(s) (thesis figure 5.7)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _curve_figure(curve: list[CurvePoint], floor: NoiseFloor | None, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name in dict.fromkeys(p.name for p in curve):
        pts = [p for p in curve if p.name == name]
        sizes = [p.train_pushes for p in pts]
        mean = np.array([np.mean(p.se2_m) for p in pts]) * 1000
        std = np.array([np.std(p.se2_m) for p in pts]) * 1000
        ax.errorbar(sizes, mean, yerr=std, marker="o", capsize=3, label=name, color=COLOURS.get(name))
    if floor is not None:
        ax.axhline(floor.recorded.se2_m * 1000, color="k", ls="--", lw=1, label="noise floor, same start")
        ax.axhline(floor.recorded_any_start.se2_m * 1000, color="k", ls=":", lw=1, label="noise floor, any start")
    ax.set_xscale("log")
    return _labelled(
        fig, ax, "training pushes", "test SE(2) error (mm)", "learning curve (same test set throughout)", path
    )


def _validation_figure(comparison: list[ModelRuns], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for runs in comparison:
        if runs.filtered or not runs.validation_curves:
            continue
        curves = np.array(runs.validation_curves) * 1000
        epochs = np.arange(1, curves.shape[1] + 1)
        ax.plot(epochs, curves.mean(axis=0), label=runs.name, color=COLOURS.get(runs.name))
        ax.fill_between(epochs, curves.min(axis=0), curves.max(axis=0), alpha=0.2, color=COLOURS.get(runs.name))
    title = "validation loss per epoch (mean, and the range of the runs)"
    return _labelled(fig, ax, "epoch", "validation SE(2) loss (mm)", title, path)


def _labelled(fig: Figure, ax: Axes, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    """Label a one-axes figure, add its legend, save it as a PNG and close it."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- feature maps (thesis 5.1.1) --------------------------------------------------------------------------------
def _rows(data: TrainingData) -> PushData:
    s = data.split
    return PushData(
        np.concatenate([s.train.x, s.validation.x, s.test.x]), np.concatenate([s.train.y, s.validation.y, s.test.y]), ()
    )


def _feature_maps(data: TrainingData, model: PushPredictor, model_name: str, out: Path) -> list[Path]:
    """Thesis figures 5.4-5.6 from the data (all splits), with `model`'s predictions over the same pushes."""
    rows = _rows(data)
    x, y = rows.x, rows.y
    half_w = float(np.max(np.abs(x[:, 1])))
    bottom = np.abs(x[:, 1] + half_w) < 1e-6  # approach on the -y face, normal +y
    left = np.abs(x[:, 0] - np.min(x[:, 0])) < 1e-6  # on the -x face
    top = np.abs(x[:, 1] - half_w) < 1e-6
    long_push = x[:, 4] >= 0.022  # table 5.1's '3 cm' on protocol 2's U(0.5, 3) cm
    orthogonal = np.abs(x[:, 3]) < 0.1
    centred = np.abs(x[:, 0]) < 0.02
    paths = []

    # figure 5.5: rows of table 5.1, columns of effects
    row_specs = (
        ("approach x (m)", bottom & long_push & orthogonal, 0),
        ("approach y (m)", left & long_push & orthogonal, 1),
        ("push angle (rad)", bottom & centred & long_push, 3),
        ("distance (m)", bottom & centred & orthogonal, 4),
    )
    effects = (
        ("x_T (cm)", lambda t: t[:, 0] * 100),
        ("y_T (cm)", lambda t: t[:, 1] * 100),
        ("gamma_T (rad)", lambda t: t[:, 2]),
        ("moved (cm)", lambda t: np.hypot(t[:, 0], t[:, 1]) * 100),
    )
    half_l = float(np.max(np.abs(x[:, 0])))
    # the model along each row's feature, the others at the row filter's nominal push
    nominal = {0: (0.0, -half_w, math.pi / 2, 0.0, 0.026), 1: (-half_l, 0.0, 0.0, 0.0, 0.026),
               3: (0.0, -half_w, math.pi / 2, 0.0, 0.026), 4: (0.0, -half_w, math.pi / 2, 0.0, 0.026)}  # fmt: skip
    fig, axes = plt.subplots(4, 4, figsize=(13, 11))
    for i, (label, mask, col) in enumerate(row_specs):
        xs, ys = x[mask], y[mask]
        sweep = None
        if len(xs) >= 2:
            sweep = np.tile(np.array(nominal[col]), (50, 1))
            sweep[:, col] = np.linspace(xs[:, col].min(), xs[:, col].max(), 50)
        for j, (effect, of) in enumerate(effects):
            ax = axes[i, j]
            ax.scatter(xs[:, col], of(ys), s=6, alpha=0.6, label="data")
            if sweep is not None:
                ax.plot(sweep[:, col], of(model.predict(sweep)), color="tab:red", lw=1.2, label=model_name)
            ax.set_xlabel(label, fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{int(mask.sum())} pushes", fontsize=8)
            ax.set_title(effect, fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("feature map between push and effects (thesis figure 5.5; rows filtered as thesis table 5.1)")
    fig.tight_layout()
    paths.append(out / "feature_map.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    # figure 5.6: approach point on the top and bottom faces vs the rotation
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for mask, name in ((bottom & orthogonal, "bottom face"), (top & orthogonal, "top face")):
        ax.scatter(x[mask, 0], y[mask, 2], s=8, alpha=0.6, label=f"{name} (|beta| < 0.1)")
    ax.set_xlabel("approach x (m, object frame)")
    ax.set_ylabel("rotation gamma_T (rad)")
    ax.set_title("approach point in relation to object rotation (thesis figure 5.6)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "approach_rotation.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # figure 5.4: approach along the bottom face x push angle, coloured by the rotation: data and model
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    sel = bottom & long_push
    lim = max(float(np.abs(y[sel, 2]).max()) if sel.any() else 0.1, 1e-3)
    axes[0].scatter(x[sel, 0], x[sel, 3], c=y[sel, 2], cmap="coolwarm", vmin=-lim, vmax=lim, s=14)
    lo, hi = (float(x[bottom, 0].min()), float(x[bottom, 0].max())) if bottom.any() else (-0.1, 0.1)
    gx, gb = np.meshgrid(np.linspace(lo, hi, 60), np.linspace(-0.5, 0.5, 40))
    grid = np.column_stack([gx.ravel(), np.full(gx.size, -half_w), np.full(gx.size, math.pi / 2), gb.ravel(),
                            np.full(gx.size, 0.026)])  # fmt: skip
    image = axes[1].pcolormesh(gx, gb, model.predict(grid)[:, 2].reshape(gx.shape), cmap="coolwarm", vmin=-lim,
                               vmax=lim, shading="auto")  # fmt: skip
    axes[0].set_title(f"data: pushes on the bottom face, d >= 2.2 cm ({int(sel.sum())})")
    axes[1].set_title(f"{model_name}: d = 2.6 cm")
    for ax in axes:
        ax.set_xlabel("approach x (m)")
    axes[0].set_ylabel("push angle beta (rad)")
    fig.colorbar(image, ax=axes, label="rotation gamma_T (rad)")
    fig.suptitle("box approach effects (thesis figure 5.4)")
    paths.append(out / "approach_effects.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _print_uncertainty(models: list[ProbabilisticModel], console: Console) -> None:
    table = Table(title="models with uncertainty, held-out test set (one training run each)", title_justify="left")
    for col in ("model", "law", "validation SE(2) mm", "test SE(2) mm", "NLL", "% in 68 / 95: x", "y", "gamma", "joint",
                "s"):  # fmt: skip
        table.add_column(col, justify="left" if col in ("model", "law") else "right")
    for m in models:
        cover = [f"{m.test.coverage[k][0.68] * 100:.0f} / {m.test.coverage[k][0.95] * 100:.0f}"
                 for k in ("x_t_m", "y_t_m", "yaw_t_rad", "joint")]  # fmt: skip
        table.add_row(m.name, m.law, f"{m.validation_se2_m * 1000:.2f}", f"{m.test.se2_m * 1000:.2f}",
                      f"{m.test.nll:.3f}", *cover, f"{m.seconds:.0f}")  # fmt: skip
    console.print(table)


def _summary(
    comparison: list[ModelRuns], curve: list[CurvePoint], floor: NoiseFloor | None, best: ModelRuns, goal_line: str,
    figures: list[Path], cfg: LearnerConfig, out: Path, console: Console, parts: dict[str, dict[str, object] | None],
) -> None:  # fmt: skip
    table = Table(
        title="errors: mean (std) over the runs; the test set is the same pushes for both columns",
        title_justify="left",
    )
    for col in ("model", "data", "validation SE(2) mm", "translation cm", "rotation rad", "test SE(2) mm", "s/run"):
        table.add_column(col, justify="left" if col in ("model", "data") else "right")
    for r in comparison:
        table.add_row(
            r.name + (" (best on validation)" if r is best else ""), "filtered" if r.filtered else "unfiltered",
            f"{r.validation_mean() * 1000:.2f}",
            f"{r.mean('translation_cm'):.3f} ({r.std('translation_cm'):.3f})",
            f"{r.mean('rotation_rad'):.4f} ({r.std('rotation_rad'):.4f})",
            f"{r.mean('se2_m') * 1000:.2f} ({r.std('se2_m') * 1000:.2f})", f"{np.mean(r.seconds):.1f}",
        )  # fmt: skip
    console.print(table)
    if floor is not None:
        console.print(
            f"noise floor ({floor.pushes_count} pushes x {floor.repeats_count} repeats): "
            f"process {floor.process.se2_m * 1000:.2f} mm, "
            f"as recorded {floor.recorded.se2_m * 1000:.2f} mm (same start), "
            f"{floor.recorded_any_start.se2_m * 1000:.2f} mm (any start in the inner zone)"
        )
    summary = {
        "protocol": cfg.protocol.model_dump(),
        "models": [
            {"model": r.name, "filtered": r.filtered, "runs": len(r.errors),
             "validation_se2_m_mean": r.validation_mean(),
             **{f"{k}_mean": r.mean(k) for k in ("translation_cm", "rotation_rad", "se2_m")},
             **{f"{k}_std": r.std(k) for k in ("translation_cm", "rotation_rad", "se2_m")}}
            for r in comparison
        ],
        "best_on_validation": best.name,
        "learning_curve": [{"model": p.name, "train_pushes": p.train_pushes, "se2_m": p.se2_m,
                            "validation_se2_m": p.validation_se2_m} for p in curve],
        "noise_floor": asdict(floor) if floor else None,
        **parts,
        "goal": goal_line,
        "figures": [p.name for p in figures],
    }  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    console.print(f"figures and summary.json in {out}")
