"""The demo's report: `report.html` in the demo folder with PNG figures (exploration, model errors and learning
curve, the first planning tree, executed vs planned paths, timings) and a short summary, and `summary.json`
with every number the page shows (what a test compares with the dataset, the MCAP and the artifacts)."""

from __future__ import annotations

import html
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from lab_config import LabConfig
from protocols import codec, push_dataset
from protocols.mcap_log import read_bus_messages
from protocols.messages import PushSample, SE2Pose
from protocols.model_artifact import load_artifact
from protocols.se2 import se2_distance
from services.planner.config import PlannerConfig
from services.planner.lab_commands import plans_phrase
from services.planner.planning_cell import PlanningCell
from services.tools.demo.demo_lab import GOAL_POSE, START_POSE, DemoPaths
from services.tools.demo.demo_run import DemoOutcome


def logged_push_samples(session: Path) -> int:
    """Distinct push samples in the session's MCAP files (the last copy of each id counts once)."""
    ids = set()
    for path in sorted(session.glob("*.mcap")):
        for m in read_bus_messages(path):
            if m.key.endswith("/explorer/push_sample"):
                ids.add(codec.decode(PushSample, m.payload).sample_id)
    return len(ids)


def summary_of(outcome: DemoOutcome, paths: DemoPaths, session: Path, lab: LabConfig) -> dict[str, Any]:
    models = outcome.models
    artifacts = {}
    if models is not None:
        for name, folder in models.folders.items():
            m = load_artifact(folder).manifest
            artifacts[name] = {"model_id": m.model_id, "folder": str(folder), "test_se2_m": m.metrics.get("test_se2_m")}
    rows = push_dataset.read_table(paths.dataset).num_rows if (paths.dataset / push_dataset.CARD_FILE).exists() else 0
    steady = outcome.phase_s.get("explore_steady_pushes", 0.0)
    mpc = outcome.mpc
    open_end = outcome.open_loop[-1] if outcome.open_loop else None
    cfg = lab.services.get("planner")
    threshold = cfg.goal_threshold_m if isinstance(cfg, PlannerConfig) else 0.05
    goal_pose = SE2Pose.of(*GOAL_POSE)
    mpc_true = se2_distance(outcome.mpc_truth, goal_pose) if outcome.mpc_truth is not None else None
    open_true = se2_distance(outcome.open_loop_truth, goal_pose) if outcome.open_loop_truth is not None else None
    return {
        "session": str(session),
        "dataset_rows": rows,
        "mcap_push_samples": logged_push_samples(session),
        "pushes_per_hour": steady * 3600 / outcome.explore_s if outcome.explore_s > 0 else 0.0,
        "models": artifacts,
        "no_motion_se2_m": models.no_motion_se2_m if models else None,
        "noise_floor_se2_m": models.floor_se2_m if models else None,
        "noise_floor_any_start_se2_m": models.floor_any_start_se2_m if models else None,
        "learning_curve": models.curve if models else {},
        "uncertainty": asdict(models.uncertainty) if models and models.uncertainty else None,
        "training_s": models.seconds if models else {},
        # reached: by the sim's ground truth where it is known; the executor stops on the camera's pose
        "mpc": None if mpc is None else {
            "reached": _reached(mpc_true, threshold) if mpc_true is not None else mpc.reached,
            "camera_reached": mpc.reached, "reason": mpc.reason, "pushes": mpc.pushes_count,
            "plans": mpc.plans_count, "kept_plans": mpc.reused_plans_count, "distance_to_goal": mpc.distance_to_goal,
            "true_distance_to_goal": mpc_true, "planning_s": mpc.planning_time_s,
            "fallback_plans": mpc.fallback_plans_count, "model_switches": mpc.model_switches_count,
        },
        "open_loop": None if open_end is None else {
            "pushes": len(outcome.open_loop) - 1,
            "distance_to_goal": se2_distance(open_end, goal_pose),
            "true_distance_to_goal": open_true,
            "reached": _reached(open_true if open_true is not None else se2_distance(open_end, goal_pose), threshold),
            "reason": outcome.open_loop_reason,
        },
        "online_learning": [
            {"pushes_seen": p.pushes_seen, "model_id": p.model_id, "validation_se2_m": p.validation_se2_m,
             "test_se2_m": p.test_se2_m, "best_validation_se2_m": p.best_validation_se2_m,
             "validation_noise_m": p.validation_noise_m, "probe_spread_m": p.probe_spread_m, "accepted": p.accepted,
             "stale_count": p.stale_count, "learning_stopped": p.learning_stopped, "training_s": p.training_s}
            for p in outcome.learning
        ],
        "exploration_stop": outcome.exploration_stop,
        "explore_cap": outcome.explore_cap,
        "restarts": outcome.restarts,
        "phase_s": outcome.phase_s,
        "error": outcome.error,
    }  # fmt: skip


def _reached(distance: float, threshold: float) -> bool:
    return distance <= threshold


# --- figures ---------------------------------------------------------------------------------------------------
def _models_figure(summary: dict[str, Any], path: Path) -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.5))
    names = list(summary["models"])
    errors = [1000 * (summary["models"][n]["test_se2_m"] or 0.0) for n in names]
    axes[0].bar(names, errors, color=["tab:gray", "tab:blue", "tab:green"][: len(names)])
    lines = (
        ("no motion", "no_motion_se2_m", ":"),
        ("noise floor (same start)", "noise_floor_se2_m", "--"),
        ("noise floor (any start)", "noise_floor_any_start_se2_m", "-."),
    )
    for label, key, style in lines:
        if summary.get(key):
            axes[0].axhline(1000 * summary[key], ls=style, color="k", label=f"{label} {1000 * summary[key]:.1f}")
    axes[0].set_ylabel("test SE(2) error (mm)")
    axes[0].set_title("model errors on held-out pushes (thesis figure 5.7)")
    axes[0].legend(fontsize=8)
    curve = summary.get("learning_curve") or {}
    for name, points in curve.items():
        if points:
            n, e = zip(*points, strict=True)
            axes[1].plot(n, 1000 * np.array(e), "o-", label=name)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("training pushes")
    axes[1].set_ylabel("test SE(2) error (mm)")
    axes[1].set_title("learning curve (one run per point)" if curve else "learning curve: not in --quick")
    if curve:
        axes[1].legend()
    _reliability(axes[2], summary.get("uncertainty"))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _reliability(ax: Axes, u: dict[str, Any] | None) -> None:
    """The probabilistic model's joint reliability on the test set: on the diagonal when calibrated."""
    ax.plot([0, 1], [0, 1], color="k", lw=0.8, ls="--")
    if u:
        ax.plot(u["reliability_levels"], u["joint_reliability"], "o-", ms=3, color="tab:purple", label=u["model"])
        ax.legend(loc="upper left")
    ax.set_xlabel("nominal coverage of the predicted (x, y, gamma) region")
    ax.set_ylabel("fraction of test outcomes inside")
    ax.set_title("calibration of the model's uncertainty" if u else "no probabilistic model trained")


def _plan_figures(outcome: DemoOutcome, lab: LabConfig, folder: Path) -> list[Path]:
    from services.tools.plan_bench.plan_report import _box, _table

    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    cell = PlanningCell.for_lab(lab, cfg)
    out = []
    first = outcome.mpc_plans[0] if outcome.mpc_plans else None
    if first is not None and first.tree is not None:
        fig, ax = plt.subplots(figsize=(7, 6))
        _table(ax, cell)
        poses = np.array(first.tree.poses).reshape(-1, 3)
        for child, parent in enumerate(first.tree.parents):
            if parent >= 0:
                edge = np.stack([poses[parent, :2], poses[child, :2]])
                ax.plot(edge[:, 0], edge[:, 1], color="tab:green", lw=0.5, alpha=0.5)
        planned = np.array([first.start.as_tuple(), *(p.as_tuple() for p in first.predicted_poses)])
        ax.plot(planned[:, 0], planned[:, 1], "k-", lw=2, label=f"first plan: {len(first.pushes)} pushes")
        _box(ax, cell, START_POSE, color="tab:blue", lw=1.5)
        _box(ax, cell, GOAL_POSE, color="tab:green", lw=1.5, ls="--")
        ax.set_title(f"planning tree, chained on RRT: {len(poses)} nodes, {first.planning_time_s:.2f} s")
        ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        out.append(folder / "planning_tree.png")
        fig.savefig(out[-1], dpi=100)
        plt.close(fig)
    if first is not None and outcome.mpc is not None:
        fig, ax = plt.subplots(figsize=(7, 6))
        _table(ax, cell)
        planned = np.array([first.start.as_tuple(), *(p.as_tuple() for p in first.predicted_poses)])
        ax.plot(planned[:, 0], planned[:, 1], "--", color="tab:purple", label="first plan (predicted)")
        mpc = np.array([p.as_tuple() for p in outcome.mpc.trajectory])
        if len(mpc):
            ax.plot(
                mpc[:, 0],
                mpc[:, 1],
                "-",
                color="k",
                lw=1.5,
                label=f"multi-step MPC ({outcome.mpc.pushes_count} pushes)",
            )
            _box(ax, cell, mpc[-1], color="k", lw=1.5)
        blind = np.array([p.as_tuple() for p in outcome.open_loop])
        if len(blind):
            ax.plot(blind[:, 0], blind[:, 1], "-", color="tab:red", lw=1.5, label="open loop, the same first plan")
            _box(ax, cell, blind[-1], color="tab:red", lw=1.5)
        _box(ax, cell, GOAL_POSE, color="tab:green", lw=1.5, ls="--")
        ax.set_title("executed vs planned (camera poses; thesis figure 5.13)")
        ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        out.append(folder / "executed_vs_planned.png")
        fig.savefig(out[-1], dpi=100)
        plt.close(fig)
    return out


def _online_figure(summary: dict[str, Any], path: Path) -> Path:
    """The live learning curve: each online version's validation and test error against the pushes it saw (kept:
    filled, kept back: hollow), the noise band an improvement had to clear, the probe spread, and the stop."""
    versions = summary["online_learning"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    n = [v["pushes_seen"] for v in versions]
    val = np.array([v["validation_se2_m"] for v in versions]) * 1000
    test = np.array([v["test_se2_m"] for v in versions]) * 1000
    best = np.array([v["best_validation_se2_m"] for v in versions]) * 1000
    noise = np.array([v["validation_noise_m"] for v in versions]) * 1000
    kept = np.array([v["accepted"] for v in versions], dtype=bool)
    ax.plot(n, best, color="tab:blue", label="announced version, validation")
    ax.fill_between(n, best - noise, best + noise, color="tab:blue", alpha=0.15, label="its noise (1 standard error)")
    ax.scatter(np.array(n)[kept], val[kept], color="tab:blue", zorder=3, label="version: validation (kept)")
    ax.scatter(np.array(n)[~kept], val[~kept], facecolors="none", edgecolors="tab:blue", zorder=3,
               label="kept back")  # fmt: skip
    ax.plot(n, test, color="tab:orange", marker="s", label="version: test (reported only)")
    spread = [v["probe_spread_m"] for v in versions]
    if all(s is not None for s in spread):
        ax.plot(
            n, np.array(spread, dtype=float) * 1000, color="tab:green", linestyle=":", label="probe spread (1 sigma)"
        )
    stopped = next((v["pushes_seen"] for v in versions if v["learning_stopped"]), None)
    if stopped is not None:
        ax.axvline(stopped, color="tab:red", linestyle="--", label=f"stopping rule holds at {stopped} pushes")
    ax.set_xlabel("pushes in the dataset")
    ax.set_ylabel("SE(2) error [mm]")
    ax.set_title("online learning while exploring (the learner's learner/progress stream)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _timings_figure(summary: dict[str, Any], outcome: DemoOutcome, path: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    phases = {k: v for k, v in summary["phase_s"].items() if not k.startswith("explore_steady")}
    axes[0].barh(list(phases), list(phases.values()), color="tab:blue")
    axes[0].set_xlabel("seconds")
    axes[0].set_title(f"demo phases; exploring at {summary['pushes_per_hour']:,.0f} pushes/h")
    solves = [p.planning_time_s for p in outcome.mpc_plans if not p.reused]
    if solves:
        axes[1].hist(solves, bins=min(20, max(3, len(solves))), color="tab:green")
    axes[1].set_xlabel("seconds per OMPL solve")
    axes[1].set_title(f"planning: {len(solves)} solves, {sum(p.reused for p in outcome.mpc_plans)} plans kept")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# --- the page --------------------------------------------------------------------------------------------------
def _lines(summary: dict[str, Any]) -> list[str]:
    out = [f"explored {summary['dataset_rows']} pushes at {summary['pushes_per_hour']:,.0f} pushes/h "
           f"({summary['mcap_push_samples']} push samples in the session log)"]  # fmt: skip
    versions = summary["online_learning"]
    if versions:
        last = versions[-1]
        out.append(
            f"online learning: {len(versions)} versions ({sum(v['accepted'] for v in versions)} kept), the last at "
            f"{last['pushes_seen']} pushes: validation {1000 * last['best_validation_se2_m']:.1f} mm (announced), "
            f"test {1000 * last['test_se2_m']:.1f} mm"
        )
    stop = summary["exploration_stop"]
    cap = summary["explore_cap"]
    out.append(f"exploring ended before its cap of {cap}: {stop}" if stop else
               f"exploring ended at its cap of {cap} pushes (the stopping rule did not hold)")  # fmt: skip
    for name, m in summary["models"].items():
        out.append(f"{name}: test SE(2) error {1000 * (m['test_se2_m'] or 0):.1f} mm ({m['model_id']})")
    u = summary.get("uncertainty")
    if u:
        out.append(
            f"{u['model']} (with uncertainty): test SE(2) error {1000 * u['test_se2_m']:.1f} mm, NLL {u['nll']:.2f} "
            f"nats per push, {100 * u['joint_coverage']['0.68']:.0f} % of outcomes inside its 68 % region and "
            f"{100 * u['joint_coverage']['0.95']:.0f} % inside its 95 % region; with the box's pose as input "
            f"{1000 * u['pose_test_se2_m']:.1f} mm"
        )
    floor = summary.get("noise_floor_se2_m")
    if floor:
        anywhere = 1000 * summary["noise_floor_any_start_se2_m"]
        out.append(f"noise floor: {1000 * floor:.1f} mm from one start, {anywhere:.1f} mm from any start (inner zone)")
    mpc = summary.get("mpc")
    if mpc:
        why = mpc["reason"] or "the true pose is not within the threshold"
        verdict = "reached the goal" if mpc["reached"] else f"did not reach the goal: {why}"
        truth = mpc.get("true_distance_to_goal")
        camera = f"camera {mpc['distance_to_goal']:.3f}"
        truly = f"true pose {truth:.3f}, {camera}" if truth is not None else camera
        # a summary older than the fallback and switch counts: none said
        plans = plans_phrase(mpc["plans"], mpc["kept_plans"], mpc.get("fallback_plans", 0),
                             mpc.get("model_switches", 0))  # fmt: skip
        out.append(f"multi-step MPC (chained): {verdict} in {mpc['pushes']} pushes, {plans}, final SE(2) distance "
                   f"{truly}")  # fmt: skip
    else:
        out.append("multi-step MPC: not run" + (f" ({summary['error']})" if summary["error"] else ""))
    blind = summary.get("open_loop")
    if blind:
        why = f" ({blind['reason']})" if blind["reason"] else ""
        truth = blind.get("true_distance_to_goal")
        where = f"true pose {truth:.3f}, camera " if truth is not None else ""
        out.append(
            f"open loop, the same first plan: {blind['pushes']} pushes, final SE(2) distance "
            f"{where}{blind['distance_to_goal']:.3f}{why}"
        )
    out.append("restarts: " + (", ".join(f"{s} {n}" for s, n in summary["restarts"].items()) or "none"))
    if summary["error"]:
        out.append(f"stopped early: {summary['error']}")
    return out


def write_demo_report(outcome: DemoOutcome, paths: DemoPaths, session: Path, lab: LabConfig) -> dict[str, Any]:
    from services.explorer.report import write_explore_report

    paths.figures.mkdir(parents=True, exist_ok=True)
    summary = summary_of(outcome, paths, session, lab)
    figures: list[Path] = []
    if summary["dataset_rows"]:
        figures += write_explore_report(paths.dataset, paths.figures / "explore").figures
    if summary["online_learning"]:
        figures.append(_online_figure(summary, paths.figures / "online_learning.png"))
    if summary["models"]:
        figures.append(_models_figure(summary, paths.figures / "models.png"))
    figures += _plan_figures(outcome, lab, paths.figures)
    figures.append(_timings_figure(summary, outcome, paths.figures / "timings.png"))
    summary["figures"] = [str(f.relative_to(paths.out)) for f in figures]
    (paths.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    items = "".join(f"<li>{html.escape(line)}</li>" for line in _lines(summary))
    imgs = "".join(
        f'<figure><img src="{html.escape(f)}" alt="{html.escape(Path(f).stem)}"><figcaption>{html.escape(Path(f).stem)}'
        f"</figcaption></figure>"
        for f in summary["figures"]
    )
    paths.report.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>pushlab demo</title><style>"
        "body{font-family:sans-serif;max-width:1300px;margin:2em auto}img{max-width:100%;border:1px solid #ccc}"
        "figure{margin:1em 0}</style></head><body><h1>pushlab demo: explore, learn, plan, execute</h1>"
        f"<p>session <code>{html.escape(str(session))}</code></p><ul>{items}</ul>{imgs}</body></html>"
    )
    summary["lines"] = _lines(summary)
    return summary
