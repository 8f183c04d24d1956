"""Where an exploration's pushes start: a grid of square cells over the table and a histogram of the box's yaw
modulo its symmetry, counted from the samples' start poses. Random exploration drifts (a box pushed at random
wanders, and one quadrant of the inner zone can hold 20 times the pushes of the opposite one); a model learns
least where data is scarce (Ma & Rodriguez 2018 name this collection bias), so the explorer steers by these counts
(`push_choice.py`) and `pushlab report explore` prints them. Pure: poses in, counts and shares out."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from protocols.messages import SE2Pose

Cell = tuple[int, int]

#: issue 26's even coverage: every inner cell holds at least this share of the pushes ...
MIN_CELL_SHARE = 0.02
#: ... and no yaw bin holds fewer than this fraction of the mean bin's
MIN_YAW_BIN_RATIO = 0.5
#: the scarcity potential's slope: what one cell pitch (or one yaw bin) of way to go weighs, in mean cells' counts
TRAVEL_COST = 0.3


@dataclass(frozen=True)
class CoverageSummary:
    """How even the coverage is: the inner cells' smallest share of all pushes, how many inner cells are empty,
    and the smallest yaw bin against the mean bin."""

    pushes: int
    inner_cells: int
    min_cell_share: float
    empty_cells: int
    min_yaw_bin_ratio: float

    @property
    def even(self) -> bool:
        return self.min_cell_share >= MIN_CELL_SHARE and self.min_yaw_bin_ratio >= MIN_YAW_BIN_RATIO

    def text(self) -> str:
        verdict = "even" if self.even else f"NOT even (wanted >= {MIN_CELL_SHARE:.0%} and >= {MIN_YAW_BIN_RATIO}x)"
        return (
            f"{self.pushes} pushes; {self.inner_cells} cells in the inner zone: the emptiest holds "
            f"{self.min_cell_share:.1%} of the pushes ({self.empty_cells} empty); the smallest yaw bin "
            f"{self.min_yaw_bin_ratio:.2f}x the mean: {verdict}"
        )


@dataclass
class Coverage:
    """Counts of start poses. `cell_m`: the grid's pitch, cells aligned on the table centre's axes (a cell's
    corner is at the centre); `inner_radius_m`: the cells whose centre lies inside it are the ones coverage is
    judged on; `yaw_period_rad`: the box's symmetry (pi for a rectangle the same both ways round, 2 pi when its
    load makes the ends differ), cut into `yaw_bins` bins."""

    cell_m: float
    inner_radius_m: float
    yaw_period_rad: float
    yaw_bins: int
    cells: Counter[Cell] = field(default_factory=Counter)
    yaw_counts: list[int] = field(default_factory=list)
    total: int = 0

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.inner_radius_m > 0 and self.yaw_period_rad > 0 and self.yaw_bins >= 1):
            raise ValueError(
                f"coverage needs a positive cell ({self.cell_m} m), inner radius ({self.inner_radius_m} m), yaw "
                f"period ({self.yaw_period_rad} rad) and at least one yaw bin ({self.yaw_bins})"
            )
        if not self.yaw_counts:
            self.yaw_counts = [0] * self.yaw_bins

    # --- counting ------------------------------------------------------------------------------------------
    def cell_of(self, x_m: float, y_m: float) -> Cell:
        return math.floor(x_m / self.cell_m), math.floor(y_m / self.cell_m)

    def yaw_bin_of(self, yaw_rad: float) -> int:
        return min(int((yaw_rad % self.yaw_period_rad) / self.yaw_period_rad * self.yaw_bins), self.yaw_bins - 1)

    def add(self, pose: SE2Pose) -> None:
        if not all(math.isfinite(v) for v in pose.as_tuple()):
            raise ValueError(f"a start pose to count holds NaN or infinity: {pose.as_tuple()}")
        self.cells[self.cell_of(pose.x_m, pose.y_m)] += 1
        self.yaw_counts[self.yaw_bin_of(pose.yaw_rad)] += 1
        self.total += 1

    def add_all(self, poses: Iterable[SE2Pose]) -> Coverage:
        for pose in poses:
            self.add(pose)
        return self

    def inner_cells(self) -> list[Cell]:
        """The cells whose centre lies inside the inner zone."""
        reach = math.ceil(self.inner_radius_m / self.cell_m)
        return [
            (i, j)
            for i in range(-reach, reach)
            for j in range(-reach, reach)
            if math.hypot((i + 0.5) * self.cell_m, (j + 0.5) * self.cell_m) < self.inner_radius_m
        ]

    # --- judging -------------------------------------------------------------------------------------------
    def scarcity(self, pose: SE2Pose) -> float:
        """`scarcities` of one pose."""
        return float(self.scarcities(np.array([pose.as_tuple()]))[0])

    def scarcities(self, poses: np.ndarray) -> np.ndarray:
        """How far a start at each of (n, 3) table poses is from where starts are wanted (lower: more wanted), as a
        potential that falls toward scarce places all the way there, so pushes shorter than a cell still tell
        their ends apart: over the inner cells, the least of (the cell's count over the mean cell's +
        `TRAVEL_COST` per cell pitch from the pose to its centre); plus the same over the yaw bins (per bin
        width, round the circle). A pose beyond the inner zone adds one (only pushes toward the centre are
        allowed there: a detour, not a goal)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        n = max(self.total, 1)
        inner = self.inner_cells()
        if inner:
            centres = (np.array(inner, dtype=float) + 0.5) * self.cell_m
            counts = np.array([self.cells.get(c, 0) for c in inner], dtype=float) / (n / len(inner))
            way = np.hypot(poses[:, None, 0] - centres[None, :, 0], poses[:, None, 1] - centres[None, :, 1])
            place = (counts[None, :] + TRAVEL_COST * way / self.cell_m).min(axis=1)
        else:
            place = np.zeros(len(poses))
        place = place + (np.hypot(poses[:, 0], poses[:, 1]) >= self.inner_radius_m)
        width = self.yaw_period_rad / self.yaw_bins
        at = np.mod(poses[:, 2], self.yaw_period_rad) / width  # in bin widths
        bins = np.arange(self.yaw_bins) + 0.5
        apart = np.abs(at[:, None] - bins[None, :])
        apart = np.minimum(apart, self.yaw_bins - apart)
        yaw_counts = np.array(self.yaw_counts, dtype=float) / (n / self.yaw_bins)
        turn = (yaw_counts[None, :] + TRAVEL_COST * apart).min(axis=1)
        return place + turn

    def summary(self) -> CoverageSummary:
        inner = self.inner_cells()
        counts = [self.cells[c] for c in inner]
        mean_bin = self.total / self.yaw_bins if self.total else 0.0
        return CoverageSummary(
            pushes=self.total,
            inner_cells=len(inner),
            min_cell_share=min(counts) / self.total if self.total and counts else 0.0,
            empty_cells=sum(1 for c in counts if c == 0),
            min_yaw_bin_ratio=min(self.yaw_counts) / mean_bin if mean_bin else 0.0,
        )
