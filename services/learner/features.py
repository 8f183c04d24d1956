"""Features of thesis 3.3.1 from a push dataset: X = (x_A, y_A, alpha, beta, d), Y = (x_T, y_T, gamma_T), the
transform from P to P' in the object frame at P, optionally X extended by the box's pose on the table; the 'failed
attempts' filter of thesis 3.3.4; a seeded split. Pure: tables in, arrays out."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from protocols.model_artifact import POSE_INPUTS, THESIS_INPUTS, pose_inputs
from protocols.se2 import relative_arrays, se2_distance_arrays

Vec = NDArray[np.float64]


class FeatureError(ValueError):
    """A dataset that cannot give features (missing columns, NaN, too few rows)."""


@dataclass(frozen=True)
class PushData:
    x: Vec  # (n, 5) thesis inputs, or (n, 9) with the box's pose (`inputs` names the columns)
    y: Vec  # (n, 3)
    sample_ids: tuple[str, ...]
    start: Vec | None = None  # (n, 3) the box's table-frame pose at each push's start, where the data has it
    inputs: tuple[str, ...] = THESIS_INPUTS

    def __len__(self) -> int:
        return len(self.x)

    @property
    def takes_pose(self) -> bool:
        return self.inputs != THESIS_INPUTS

    def subset(self, index: NDArray[np.int64]) -> PushData:
        start = None if self.start is None else self.start[index]
        return PushData(self.x[index], self.y[index], tuple(self.sample_ids[i] for i in index), start, self.inputs)

    def with_pose(self) -> PushData:
        """The same pushes with the box's pose at the start as four more inputs (model_artifact.POSE_INPUTS)."""
        if self.takes_pose:
            return self
        if self.start is None:
            raise FeatureError("these pushes carry no start pose: the box's pose cannot be an input")
        x = np.column_stack([self.x, pose_inputs(self.start)])
        return PushData(x, self.y, self.sample_ids, self.start, THESIS_INPUTS + POSE_INPUTS)

    def thesis_only(self) -> PushData:
        """The same pushes with the thesis's inputs alone."""
        return PushData(self.x[:, : len(THESIS_INPUTS)], self.y, self.sample_ids, self.start, THESIS_INPUTS)


def push_data(table: pa.Table) -> PushData:
    """X and Y of every row of a dataset table (protocols.push_dataset.read_table)."""
    needed = (*THESIS_INPUTS, "start_x_m", "start_y_m", "start_yaw_rad", "result_x_m", "result_y_m", "result_yaw_rad")
    missing = [c for c in (*needed, "sample_id") if c not in table.column_names]
    if missing:
        raise FeatureError(f"the dataset has no column(s) {missing}")
    cols = {c: np.asarray(table.column(c).to_numpy(zero_copy_only=False), dtype=float) for c in needed}
    x = np.column_stack([cols[c] for c in THESIS_INPUTS])
    start = np.column_stack([cols["start_x_m"], cols["start_y_m"], cols["start_yaw_rad"]])
    result = np.column_stack([cols["result_x_m"], cols["result_y_m"], cols["result_yaw_rad"]])
    ids = tuple(str(v) for v in table.column("sample_id").to_pylist())
    bad = ~(np.isfinite(x).all(axis=1) & np.isfinite(start).all(axis=1) & np.isfinite(result).all(axis=1))
    if bad.any():
        raise FeatureError(
            f"{int(bad.sum())} row(s) hold NaN or infinite values, e.g. sample {ids[int(np.argmax(bad))]}"
        )
    return PushData(x, relative_arrays(result, start), ids, start)


def moved(data: PushData, min_movement_m: float, rotation_weight_m_per_rad: float) -> NDArray[np.bool_]:
    """Which pushes moved the box at least `min_movement_m` (SE(2) distance of the transform): thesis 3.3.4's
    filter keeps these, dropping failed attempts."""
    return se2_distance_arrays(data.y, np.zeros_like(data.y), rotation_weight_m_per_rad) >= min_movement_m


@dataclass(frozen=True)
class Split:
    train: PushData
    validation: PushData
    test: PushData

    def with_pose(self) -> Split:
        """The same split, every part with the box's pose as input."""
        return Split(self.train.with_pose(), self.validation.with_pose(), self.test.with_pose())


def split(data: PushData, test_ratio: float, validation_ratio: float, seed: int) -> Split:
    """A seeded shuffle into test (held out from everything), validation and training."""
    n = len(data)
    n_test = round(n * test_ratio)
    n_val = round((n - n_test) * validation_ratio)
    if n - n_test - n_val < 2 or n_val < 1 or n_test < 1:
        raise FeatureError(f"{n} samples are too few to split into training, validation and test sets")
    order = np.random.default_rng(seed).permutation(n)
    return Split(
        train=data.subset(order[n_test + n_val :]),
        validation=data.subset(order[n_test : n_test + n_val]),
        test=data.subset(order[:n_test]),
    )


def stable_parts(sample_ids: tuple[str, ...], test_ratio: float, validation_ratio: float, seed: int) -> np.ndarray:
    """0 test, 1 validation, 2 training for each sample, by a hash of its id and the seed alone: a push keeps its
    part however many pushes the dataset grows by (online learning never moves a test push into training)."""
    u = np.array(
        [int.from_bytes(hashlib.sha256(f"{seed}:{i}".encode()).digest()[:8], "big") / 2.0**64 for i in sample_ids]
    )
    validation_edge = test_ratio + (1.0 - test_ratio) * validation_ratio
    return np.where(u < test_ratio, 0, np.where(u < validation_edge, 1, 2))


def split_by_id(data: PushData, test_ratio: float, validation_ratio: float, seed: int) -> Split:
    """`split`'s parts chosen by `stable_parts` instead of a shuffle."""
    part = stable_parts(data.sample_ids, test_ratio, validation_ratio, seed)
    counts = [int((part == k).sum()) for k in (0, 1, 2)]
    if counts[2] < 2 or counts[1] < 1 or counts[0] < 1:
        raise FeatureError(f"{len(data)} samples are too few to split into training, validation and test sets")
    return Split(
        train=data.subset(np.flatnonzero(part == 2)),
        validation=data.subset(np.flatnonzero(part == 1)),
        test=data.subset(np.flatnonzero(part == 0)),
    )
