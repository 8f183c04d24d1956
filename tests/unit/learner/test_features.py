"""Thesis 3.3.1 features from a real (sim-made) dataset: the transform P -> P' in P's frame, the failed-attempts
filter, the split, and refusals that name the bad row or column."""

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from protocols import push_dataset
from protocols.se2 import SE2Pose
from services.learner.features import FeatureError, moved, push_data, split

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"


def test_the_output_is_the_transform_from_p_to_p_prime_in_the_frame_of_p() -> None:
    table = push_dataset.read_table(FIXTURE)
    data = push_data(table)
    assert data.x.shape == (400, 5) and data.y.shape == (400, 3)
    row = table.slice(7, 1).to_pylist()[0]
    start = SE2Pose.of(row["start_x_m"], row["start_y_m"], row["start_yaw_rad"])
    result = SE2Pose.of(row["result_x_m"], row["result_y_m"], row["result_yaw_rad"])
    t = result.relative_to(start)
    i = data.sample_ids.index(row["sample_id"])
    assert data.y[i] == pytest.approx([t.x_m, t.y_m, t.yaw_rad], abs=1e-12)
    assert data.x[i] == pytest.approx(
        [row[c] for c in ("approach_x_m", "approach_y_m", "approach_normal_rad", "push_angle_rad", "distance_m")]
    )


def test_bad_rows_and_missing_columns_are_named() -> None:
    table = push_dataset.read_table(FIXTURE)
    values = table.column("result_x_m").to_pylist()
    values[3] = float("nan")
    broken = table.set_column(table.column_names.index("result_x_m"), "result_x_m", pa.array(values))
    with pytest.raises(FeatureError, match=r"1 row\(s\) hold NaN.*sample " + table.column("sample_id")[3].as_py()):
        push_data(broken)
    with pytest.raises(FeatureError, match="distance_m"):
        push_data(table.drop_columns(["distance_m"]))


def test_the_filter_drops_pushes_that_did_not_move_the_box() -> None:
    data = push_data(push_dataset.read_table(FIXTURE))
    movement = np.hypot(data.y[:, 0], data.y[:, 1]) + 0.5 * np.abs(data.y[:, 2])
    keep = moved(data, 0.005, 0.5)
    assert np.all(movement[keep] >= 0.005) and np.all(movement[~keep] < 0.005)
    assert keep.mean() > 0.9  # the explorer's pushes nearly always move the box
    median = float(np.median(movement))
    assert moved(data, median, 0.5).sum() == pytest.approx(len(data) / 2, abs=1)


def test_the_split_is_seeded_disjoint_and_complete() -> None:
    data = push_data(push_dataset.read_table(FIXTURE))
    a, b = split(data, 0.2, 0.2, seed=3), split(data, 0.2, 0.2, seed=3)
    assert a.test.sample_ids == b.test.sample_ids
    ids = [set(s.sample_ids) for s in (a.train, a.validation, a.test)]
    assert sum(len(s) for s in ids) == 400 and not (ids[0] & ids[1] or ids[0] & ids[2] or ids[1] & ids[2])
    assert (len(a.test), len(a.validation)) == (80, 64)
    with pytest.raises(FeatureError, match="too few"):
        split(data.subset(np.arange(3)), 0.2, 0.2, seed=0)


def test_filtered_and_unfiltered_training_data_share_their_test_pushes() -> None:
    """Figure 5.7's two columns: the filter drops failed attempts from training and validation, never from the
    test set (it used to filter first and split after, so the columns were judged on different pushes)."""
    from services.learner.config import LearnerConfig
    from services.learner.training_data import load_training_data

    cfg = LearnerConfig()
    every, kept = (load_training_data([FIXTURE], cfg, filtered=f) for f in (False, True))
    assert every.split.test.sample_ids == kept.split.test.sample_ids
    assert kept.dropped_count > 0
    assert len(kept.split.train) + len(kept.split.validation) + kept.dropped_count == len(every.split.train) + len(
        every.split.validation
    )
    assert set(kept.split.train.sample_ids) <= set(every.split.train.sample_ids)
    assert every.split_signature(cfg) != kept.split_signature(cfg)
