"""`pushlab report explore`: the thesis's exploration figures (5.1-5.3) from a push dataset, as PNGs, and the
counts they rest on. Reads the dataset with `protocols.push_dataset`; the box outline and the zones come from
the dataset's card (what the data was collected with)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from lab_config.cell import BoxConfig, CellConfig, ZonesConfig
from protocols import push_dataset
from protocols.messages import SE2Pose
from protocols.se2 import wrap_angle
from services.explorer.config import ExplorerConfig
from services.explorer.coverage import MIN_CELL_SHARE, MIN_YAW_BIN_RATIO, Coverage, CoverageSummary
from services.explorer.push_choice import coverage_of

#: the box's sides by their inward normal (object frame, thesis 3.1)
SIDES = {"-y side": math.pi / 2, "+x side": math.pi, "+y side": -math.pi / 2, "-x side": 0.0}


def side_of(normal_rad: float) -> str:
    return min(SIDES, key=lambda s: abs(wrap_angle(normal_rad - SIDES[s])))


@dataclass(frozen=True)
class ExploreReport:
    figures: list[Path]
    counts: dict[str, int]
    coverage: CoverageSummary  # of the start poses, on the explorer's default grid (issue 26)


def start_coverage(col: dict[str, np.ndarray], box: BoxConfig, zones: ZonesConfig) -> Coverage:
    """The start poses' coverage on the explorer's default grid and yaw bins."""
    starts = zip(col["start_x_m"], col["start_y_m"], col["start_yaw_rad"], strict=True)
    cell = CellConfig(box=box, zones=zones)
    return coverage_of(ExplorerConfig(), cell).add_all(SE2Pose.of(x, y, yaw) for x, y, yaw in starts)


def write_explore_report(dataset: Path, out: Path | None = None) -> ExploreReport:
    card = push_dataset.read_card(dataset)
    table = push_dataset.read_table(dataset)
    if table.num_rows == 0:
        raise push_dataset.DatasetFormatError(f"{dataset}: no samples to report on")
    col = {name: np.asarray(table.column(name).to_pylist()) for name in table.column_names if name != "snapshot_files"}
    box = BoxConfig.model_validate(card.config.get("box", {})) if card.config.get("box") else BoxConfig()
    zones = ZonesConfig.model_validate(card.config["zones"]) if card.config.get("zones") else ZonesConfig()
    out = out or dataset / "report"
    out.mkdir(parents=True, exist_ok=True)
    title = f"{card.name}: protocol {card.protocol}, object {card.object_variant}, {table.num_rows} pushes"
    figures = [
        _pushes_on_outline(col, box, title, out / "fig5_1_pushes_on_the_box.png"),
        _positions_and_orientations(col, zones, title, out / "fig5_2_box_positions.png"),
        _direction_vs_distance(col, title, out / "fig5_3_push_direction_distance.png"),
    ]
    coverage = start_coverage(col, box, zones)
    figures.append(_coverage_figure(coverage, title, out / "coverage_of_the_table.png"))
    counts = push_dataset.sample_counts(table)
    for side in SIDES:
        counts[f"side {side}"] = int(sum(side_of(a) == side for a in col["approach_normal_rad"]))
    return ExploreReport(figures, counts, coverage.summary())


def _coverage_figure(cov: Coverage, title: str, path: Path) -> Path:
    """Each inner cell's share of the pushes that started in it, and the yaw histogram over the box's symmetry,
    against issue 26's marks (2 % a cell; half the mean bin)."""
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110)
    inner = cov.inner_cells()
    n = max(cov.total, 1)
    for i, j in inner:
        share = cov.cells[(i, j)] / n
        x0, y0 = i * cov.cell_m, j * cov.cell_m
        colour = plt.cm.viridis(min(share / (4 * MIN_CELL_SHARE), 1.0))
        ax.add_patch(plt.Rectangle((x0, y0), cov.cell_m, cov.cell_m, facecolor=colour, edgecolor="white"))
        ax.text(x0 + cov.cell_m / 2, y0 + cov.cell_m / 2, f"{share:.1%}", ha="center", va="center", fontsize=7,
                color="red" if share < MIN_CELL_SHARE else "white")  # fmt: skip
    a = np.linspace(0, 2 * math.pi, 200)
    ax.plot(cov.inner_radius_m * np.cos(a), cov.inner_radius_m * np.sin(a), "g--", lw=1)
    lim = cov.inner_radius_m * 1.15
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (table frame)")
    ax.set_ylabel("y [m]")
    ax.set_title(f"share of pushes starting in each {cov.cell_m * 100:.0f} cm cell (red: < {MIN_CELL_SHARE:.0%})",
                 fontsize=9)  # fmt: skip
    width = math.degrees(cov.yaw_period_rad) / cov.yaw_bins
    hist.bar([k * width for k in range(cov.yaw_bins)], cov.yaw_counts, width=width * 0.9, align="edge")
    hist.axhline(MIN_YAW_BIN_RATIO * cov.total / cov.yaw_bins, color="red", ls="--", lw=1, label="half the mean")
    hist.set_xlabel(f"box yaw before the push, modulo {math.degrees(cov.yaw_period_rad):.0f} deg [deg]")
    hist.set_ylabel("pushes")
    hist.legend(fontsize=8)
    hist.set_title(cov.summary().text(), fontsize=7, wrap=True)
    return _save(fig, title, path)


def _save(fig: Figure, title: str, path: Path) -> Path:
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _pushes_on_outline(col: dict[str, np.ndarray], box: BoxConfig, title: str, path: Path) -> Path:
    """Figure 5.1: every executed push as an arrow from its approach point along its direction, on the outline,
    and the counts per side."""
    fig, (ax, bars) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110, gridspec_kw={"width_ratios": [2, 1]})
    hl, hw = box.length_m / 2, box.width_m / 2
    ax.plot([-hl, hl, hl, -hl, -hl], [-hw, -hw, hw, hw, -hw], "k-", lw=1.5)
    direction = col["approach_normal_rad"] + col["push_angle_rad"]
    scale = 0.6  # arrow length: 0.6 x the push distance, so arrows stay readable
    ax.quiver(
        col["approach_x_m"],
        col["approach_y_m"],
        np.cos(direction) * col["distance_m"] * scale,
        np.sin(direction) * col["distance_m"] * scale,
        col["push_angle_rad"],
        cmap="coolwarm",
        angles="xy",
        scale_units="xy",
        scale=1.0,
        width=0.003,
        alpha=0.6,
    )
    ax.set_aspect("equal")
    ax.set_xlim(-hl - 0.04, hl + 0.04)
    ax.set_ylim(-hw - 0.04, hw + 0.04)
    ax.set_xlabel("x [m] (object frame)")
    ax.set_ylabel("y [m]")
    ax.set_title("executed pushes (colour: push angle)", fontsize=9)
    sides = [side_of(a) for a in col["approach_normal_rad"]]
    names = list(SIDES)
    bars.bar(names, [sides.count(s) for s in names], color="tab:blue")
    bars.set_ylabel("pushes")
    bars.set_title("pushes per side", fontsize=9)
    return _save(fig, title, path)


def _positions_and_orientations(col: dict[str, np.ndarray], zones: ZonesConfig, title: str, path: Path) -> Path:
    """Figure 5.2: where the box was before each push, with the zone circles, and its orientations."""
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110)
    colours = {"inner": "tab:green", "safety": "tab:orange", "emergency": "tab:red"}
    for zone, colour in colours.items():
        mask = col["zone"] == zone
        if mask.any():
            ax.scatter(col["start_x_m"][mask], col["start_y_m"][mask], s=6, c=colour, label=f"{zone} ({mask.sum()})")
    for radius, style in ((zones.inner_radius_m, "g--"), (zones.safety_radius_m, "r--")):
        a = np.linspace(0, 2 * math.pi, 200)
        ax.plot(radius * np.cos(a), radius * np.sin(a), style, lw=1)
    ax.set_aspect("equal")
    lim = zones.safety_radius_m * 1.3
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("x [m] (table frame)")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("box positions before each push, inner and safety zones", fontsize=9)
    hist.hist(np.degrees(col["start_yaw_rad"]), bins=36, range=(-180, 180), color="tab:blue")
    hist.set_xlabel("box yaw before the push [deg]")
    hist.set_ylabel("pushes")
    hist.set_title("orientation", fontsize=9)
    return _save(fig, title, path)


def _direction_vs_distance(col: dict[str, np.ndarray], title: str, path: Path) -> Path:
    """Figure 5.3: push direction (table frame) against distance, and what each push did to the box."""
    fig, (ax, moved) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110)
    start = np.stack([col["start_x_m"], col["start_y_m"]], axis=1)
    heading = col["start_yaw_rad"] + col["approach_normal_rad"] + col["push_angle_rad"]
    ax.scatter(np.degrees(np.arctan2(np.sin(heading), np.cos(heading))), col["distance_m"] * 100, s=6, alpha=0.6)
    ax.set_xlabel("push direction, table frame [deg]")
    ax.set_ylabel("push distance [cm]")
    ax.set_xlim(-180, 180)
    ax.set_title("push direction vs distance", fontsize=9)
    shift = np.hypot(col["result_x_m"] - start[:, 0], col["result_y_m"] - start[:, 1]) * 100
    turn = np.degrees(np.arctan2(np.sin(col["result_yaw_rad"] - col["start_yaw_rad"]),
                                 np.cos(col["result_yaw_rad"] - col["start_yaw_rad"])))  # fmt: skip
    moved.scatter(col["distance_m"] * 100, shift, s=6, alpha=0.6, label="translation [cm]")
    moved.scatter(col["distance_m"] * 100, np.abs(turn), s=6, alpha=0.6, label="|rotation| [deg]")
    moved.set_xlabel("push distance [cm]")
    moved.set_title("what the pushes did to the box", fontsize=9)
    moved.legend(fontsize=8)
    return _save(fig, title, path)
