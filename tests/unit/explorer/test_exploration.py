"""The exploration loop against a fake lab (isolates the logic from the bus): a written sample carries what
happened before it; a failed push, a lost service or a failed localisation writes nothing half; interventions,
rejections and retries are counted; a restarted explorer continues the dataset."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lab_config.cell import CellConfig
from protocols import push_dataset as ds
from protocols.messages import ObjectPose, PushRequest, PushResult, SE2Pose
from services.explorer.config import ExplorerConfig
from services.explorer.exploration import PushExplorer
from services.runtime.link_error import LinkError

CELL = CellConfig()


class FakeLab:
    """Moves the box by the push distance along the push direction; can be told to fail things."""

    def __init__(self, pose: SE2Pose | None = None) -> None:
        self.pose = pose or SE2Pose.of(0.0, 0.0, 0.0)
        self.resets = 0
        self.parks = 0
        self.published: list[str] = []
        self.fail_localize = 0  # the next n localisations time out
        self.refuse_push = False
        self.lose_robot = False
        self.stamp = 1000

    def localize(self, timeout_s: float) -> ObjectPose:
        self.stamp += 1
        if self.fail_localize:
            self.fail_localize -= 1
            raise LinkError("localize: no settled pose of box within 5 s")
        return ObjectPose(stamp_ns=self.stamp, pose=self.pose, quality=1.0, settled=True)

    def execute(self, request: PushRequest, timeout_s: float) -> PushResult:
        if self.lose_robot:
            raise LinkError("push: no reply on pushlab/test/robot/execute_push within 120 s")
        if self.refuse_push:
            return PushResult(request_id=request.request_id, ok=False, reason="no IK", started_ns=1, finished_ns=2)
        p, push = self.pose, request.push
        heading = p.yaw_rad + push.approach_normal_rad + push.push_angle_rad
        self.pose = SE2Pose.of(
            p.x_m + push.distance_m * math.cos(heading), p.y_m + push.distance_m * math.sin(heading), p.yaw_rad
        )
        return PushResult(
            request_id=request.request_id, ok=True, started_ns=10, contact_ns=20, finished_ns=30, snapshot_seqs=(5, 6)
        )

    def reset_box(self, reason: str) -> None:
        self.resets += 1
        self.pose = CELL.box.start_pose

    def park(self, reason: str) -> bool:
        self.parks += 1
        return True

    def fetch_frame(self, seq: int, after_ns: int) -> tuple[bytes, str] | None:
        return (b"\xff\xd8 frame %d" % seq, "jpg")

    def frame_at(self, stamp_ns: int) -> tuple[bytes, str] | None:
        return (b"\xff\xd8 frame at %d" % stamp_ns, "jpg")

    def publish(self, sample) -> None:  # type: ignore[no-untyped-def]
        self.published.append(sample.sample_id)


def _explorer(tmp_path, lab: FakeLab, **cfg) -> PushExplorer:
    folder = tmp_path / "d"
    if not (folder / ds.CARD_FILE).exists():
        ds.write_card(folder, ds.DatasetCard(name="d", protocol=2, object_variant="A", created_ns=0))
    config = ExplorerConfig(dataset_dir=str(folder), part_size_count=3, **cfg)
    return PushExplorer(config, CELL, lab, ds.DatasetWriter(folder, config.robot_id, 3), "session-1")


def test_samples_chain_their_poses_and_carry_snapshots(tmp_path):
    lab = FakeLab()
    explorer = _explorer(tmp_path, lab)
    samples = [explorer.step() for _ in range(4)]
    assert [s.sample_id for s in samples] == ["r0-000000", "r0-000001", "r0-000002", "r0-000003"]
    for a, b in itertools.pairwise(samples):
        assert b.start_pose == a.result_pose  # P' reused as the next P, as in thesis 4.1.2
    s = samples[0]
    assert s.snapshot_files == tuple(f"snapshots/r0-000000_{m}.jpg" for m in ("before", "contact", "after"))
    assert (tmp_path / "d" / s.snapshot_files[1]).read_bytes() == b"\xff\xd8 frame 6"
    assert (s.push_started_ns, s.contact_ns, s.push_finished_ns, s.session) == (10, 20, 30, "session-1")
    assert lab.published == [x.sample_id for x in samples]
    assert ds.read_samples(tmp_path / "d") == samples


def test_the_emergency_zone_is_an_intervention_counted_in_the_next_sample(tmp_path):
    lab = FakeLab(SE2Pose.of(0.3, 0.0, 0.0))
    explorer = _explorer(tmp_path, lab)
    assert explorer.step() is None and lab.resets == 1
    sample = explorer.step()
    assert sample.interventions_count == 1 and sample.zone == "inner"
    assert explorer.step().interventions_count == 0


def test_safety_zone_rejections_are_counted(tmp_path):
    explorer = _explorer(tmp_path, FakeLab(SE2Pose.of(0.15, 0.0, 0.0)))
    sample = explorer.step()
    assert sample.zone == "safety" and sample.rejections_count > 0


def test_a_refused_push_writes_nothing_and_the_next_attempt_localises_afresh(tmp_path):
    lab = FakeLab()
    explorer = _explorer(tmp_path, lab)
    explorer.step()
    lab.refuse_push = True
    stamp = lab.stamp
    assert explorer.step() is None and explorer.failed_pushes == 1
    lab.refuse_push = False
    sample = explorer.step()
    assert sample.sample_id == "r0-000001" and sample.start_stamp_ns > stamp
    assert len(ds.read_samples(tmp_path / "d")) == 2


def test_a_lost_robot_is_a_link_error_and_nothing_is_written(tmp_path):
    lab = FakeLab()
    lab.lose_robot = True
    explorer = _explorer(tmp_path, lab)
    with pytest.raises(LinkError, match="execute_push"):
        explorer.step()
    assert ds.read_samples(tmp_path / "d") == []


def test_a_failed_localisation_parks_the_arm_retries_and_is_counted(tmp_path):
    lab = FakeLab()
    explorer = _explorer(tmp_path, lab, localize_retries_count=2)
    explorer.step()
    lab.fail_localize = 2  # P' fails twice, then the camera sees the box
    sample = explorer.step()
    assert sample.localize_retries_count == 2 and lab.parks == 2
    lab.fail_localize = 3  # more than the retries allow: nothing written, the caller pauses
    with pytest.raises(LinkError, match="no settled pose"):
        explorer.step()
    assert len(ds.read_samples(tmp_path / "d")) == 2


def test_a_restarted_explorer_continues_the_dataset_and_stops_at_its_quota(tmp_path):
    lab = FakeLab()
    first = _explorer(tmp_path, lab, pushes_count=5)
    for _ in range(3):
        first.step()
    first.writer.close()
    again = _explorer(tmp_path, lab, pushes_count=5)
    assert again.written == 3 and not again.done
    assert again.step().sample_id == "r0-000003"
    again.step()
    assert again.done
    ids = [s.sample_id for s in ds.read_samples(tmp_path / "d")]
    assert ids == [f"r0-{i:06d}" for i in range(5)]


def test_a_push_whose_snapshot_the_camera_missed_is_not_written_and_the_next_starts_afresh(tmp_path) -> None:
    lab = FakeLab()
    events: list[tuple[str, str]] = []
    explorer = _explorer(tmp_path, lab)
    explorer.on_event = lambda level, event, message: events.append((event, message))
    real_fetch = lab.fetch_frame
    lab.fetch_frame = lambda seq, after_ns: None if seq == 6 else real_fetch(seq, after_ns)  # type: ignore[method-assign]
    assert explorer.step() is None and explorer.written == 0 and explorer.last_pose is None
    assert events[-1][0] == "snapshot_missing" and "no contact frame" in events[-1][1]
    assert not list((tmp_path / "d" / ds.SNAPSHOTS_DIR).iterdir())  # no frame of it left behind either
    lab.fetch_frame = real_fetch  # type: ignore[method-assign]
    sample = explorer.step()
    assert sample is not None and len(sample.snapshot_files) == 3 and explorer.failed_pushes == 1


def test_a_restarted_explorer_steers_by_the_starts_already_in_the_dataset(tmp_path) -> None:
    lab = FakeLab()
    first = _explorer(tmp_path, lab)
    written = [first.step() for _ in range(4)]
    first.writer.close()
    starts = [s.start_pose for s in written if s is not None]
    again = PushExplorer(
        first.cfg, CELL, lab, ds.DatasetWriter(first.writer.folder, "r0", 3), "session-2", starts=starts
    )
    assert again.coverage.total == len(starts) == 4
    assert again.coverage.cells == first.coverage.cells


def test_the_uncertainty_strategy_asks_for_spreads_and_falls_back_to_coverage_when_the_learner_is_silent(
    tmp_path,
) -> None:
    import numpy as np

    lab = FakeLab()
    asked: list[int] = []
    events: list[str] = []

    def silent(pushes, box_pose, timeout_s):  # type: ignore[no-untyped-def]
        asked.append(len(pushes))
        raise LinkError("predict: no reply on pushlab/test/learner/predict within 0.5 s")

    lab.predict_spreads = silent  # type: ignore[attr-defined]
    explorer = _explorer(tmp_path, lab, strategy="uncertainty", uncertainty_candidates_count=8)
    explorer.on_event = lambda level, event, message: events.append(event)
    assert explorer.step() is not None and explorer.step() is not None  # exploration goes on
    assert asked == [8, 8] and sum(explorer.fallbacks.values()) == 2 and events.count("uncertainty_fallback") == 1
    lab.predict_spreads = lambda pushes, box_pose, timeout_s: np.full(len(pushes), 0.01)  # type: ignore[attr-defined]
    assert explorer.step() is not None and sum(explorer.fallbacks.values()) == 2


@pytest.mark.parametrize(
    "answer",
    [lambda n: np.full(n, np.nan), lambda n: np.full(n, np.inf), lambda n: np.full(n, -0.01), lambda n: np.ones(n + 1),
     lambda n: np.array([]), lambda n: np.full(n, 1e300) * 0 - 1],
)  # fmt: skip
def test_spreads_that_are_nan_inf_negative_or_the_wrong_count_are_no_answer_and_exploration_goes_on(
    tmp_path, answer
) -> None:
    lab = FakeLab()
    lab.predict_spreads = lambda pushes, box_pose, timeout_s: answer(len(pushes))  # type: ignore[attr-defined]
    explorer = _explorer(tmp_path, lab, strategy="uncertainty", uncertainty_candidates_count=8)
    assert explorer.step() is not None and explorer.step() is not None
    assert list(explorer.fallbacks.values()) == [2], explorer.fallbacks  # one kind, counted twice
