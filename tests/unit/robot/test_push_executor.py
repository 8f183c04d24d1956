"""The push sequence against a kinematic stand-in for the arm (isolates the logic from RTDE and physics)."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from lab_config.cell import CellConfig
from protocols.messages import PushRequest, PushSpec, SE2Pose
from services.robot.arm_connection import ArmReading
from services.robot.config import RobotConfig
from services.robot.push_executor import PushExecutor
from services.robot.push_path import base_to_table, table_to_base

CELL = CellConfig()
CFG = RobotConfig(protective_stop_unlock_delay_s=0.0)


class KinematicArm:
    """Moves instantly; asynchronous moves finish after a few polls and pass through their line."""

    def __init__(self, unreachable=(), stop_after_moves=None):
        self.pose = table_to_base((0.0, 0.1, 0.3), CELL)
        self.moves = []
        self.unreachable = set(unreachable)
        self.stop_after_moves = stop_after_moves
        self.protective_stop = False
        self.program_running = True
        self.stop_program_at_move = None  # the controller stops the program during this (1-based) move
        self.unlocked = 0
        self._async_from = None
        self._async_to = None
        self._polls = 0

    def connect(self):
        pass

    def close(self):
        pass

    def ensure_connected(self):
        pass

    def read(self):
        if self._async_to is not None:  # halfway then arrive: lets the executor see the contact moment
            f = min(1.0, self._polls / 4)
            self.pose = [a + f * (b - a) for a, b in zip(self._async_from, self._async_to, strict=True)]
        if self.stop_program_at_move == len(self.moves) and self._async_to is not None:
            self.program_running = False  # e.g. its RTDE watchdog tripped: the motion never signals done
        return ArmReading(
            (0.0,) * 6, (0.0,) * 6, tuple(self.pose), 7, 3 if self.protective_stop else 1, self.protective_stop,
            self.program_running,
        )  # fmt: skip

    def move_l(self, pose, speed, accel, asynchronous=False):
        if self.protective_stop:
            return False
        self.moves.append((tuple(round(v, 4) for v in base_to_table(pose, CELL)), asynchronous))
        if self.stop_after_moves is not None and len(self.moves) > self.stop_after_moves:
            self.protective_stop = True
            return False
        if asynchronous:
            self._async_from, self._async_to, self._polls = list(self.pose), list(pose), 0
        else:
            self.pose = list(pose)
        return True

    def motion_done(self):
        if not self.program_running:
            return False  # the progress register keeps saying "running"
        if self._async_to is None:
            return True
        self._polls += 1
        if self._polls >= 4:
            self.pose, self._async_to = list(self._async_to), None
            return True
        return False

    def watch(self):
        reading = self.read()
        return reading, self.motion_done()

    def ik_has_solution(self, pose):
        return not any(abs(base_to_table(pose, CELL)[2] - z) < 1e-9 for z in self.unreachable)

    def stop(self, decel):
        self._async_to = None

    def unlock_protective_stop(self):
        self.unlocked += 1
        self.protective_stop = False
        return True


def _request(x=0.0, y=0.0):
    spec = PushSpec(
        border_param=0.0,
        approach_x_m=0.0,
        approach_y_m=-CELL.box.width_m / 2,
        approach_normal_rad=math.pi / 2,
        push_angle_rad=0.0,
        distance_m=0.03,
    )
    return PushRequest(request_id="p1", object_pose=SE2Pose(x_m=x, y_m=y, yaw_rad=0.0), push=spec)


def test_a_push_goes_transit_start_target_retreat_and_stamps_the_contact():
    arm, events = KinematicArm(), []
    request = _request().model_copy(update={"view_clear": False})
    result = PushExecutor(arm, CELL, CFG, lambda e, m, f: events.append(e)).execute(request)
    assert result.ok, result.reason
    assert result.started_ns <= result.contact_ns <= result.finished_ns
    heights = [(round(p[2], 3), a) for p, a in arm.moves]
    assert heights == [
        (CFG.transit_height_m, True),
        (CFG.push_height_m, True),
        (CFG.push_height_m, True),
        (CFG.retreat_height_m, True),
    ], "every motion asynchronous and watched: no arm call lasts a whole motion"
    assert events == ["push_started", "push_contact", "push_finished"]
    start, target = arm.moves[1][0], arm.moves[2][0]
    assert math.isclose(target[1] - start[1], CFG.setback_m + 0.03, abs_tol=1e-4)
    assert result.snapshot_seqs == ()


def test_a_push_from_the_camera_side_ends_where_the_arm_cannot_hide_the_tag():
    from services.robot.camera_view import hides_tag

    arm, moments = KinematicArm(), []

    def snapshot(moment):
        moments.append((moment, round(base_to_table(arm.read().tcp_pose, CELL)[2], 3)))
        return 100 + len(moments)

    request = _request(y=0.05).model_copy(update={"snapshots": True})
    result = PushExecutor(arm, CELL, CFG, snapshot=snapshot).execute(request)
    assert result.ok, result.reason
    retreat, rest = arm.moves[3][0], arm.moves[4][0]
    box_after = SE2Pose(x_m=0.0, y_m=0.08, yaw_rad=0.0)
    assert hides_tag(retreat, CELL, box_after, CFG.occluder_radius_m, CFG.occluder_height_m)
    assert not hides_tag(rest, CELL, box_after, CFG.occluder_radius_m, CFG.occluder_height_m)
    assert round(rest[2], 3) == CFG.retreat_height_m and len(arm.moves) == 5
    assert [m for m, _ in moments] == ["before", "contact"]
    assert moments[0][1] == CFG.push_height_m  # the arm stands at Start
    assert result.snapshot_seqs == (101, 102)


def test_park_lifts_then_goes_to_the_park_point():
    arm = KinematicArm()
    arm.pose = table_to_base((0.1, -0.1, 0.03), CELL)
    PushExecutor(arm, CELL, CFG).park()
    assert [m[0][2] for m in arm.moves] == [pytest.approx(CFG.transit_height_m, abs=1e-4), CFG.park_point_m[2]]
    assert arm.moves[-1][0] == tuple(round(v, 4) for v in CFG.park_point_m)


def test_outside_the_table_is_refused_without_moving():
    arm = KinematicArm()
    result = PushExecutor(arm, CELL, CFG).execute(_request(x=0.0, y=-0.3))
    assert not result.ok and "outside the table's workspace" in result.reason
    assert arm.moves == []


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_push_with_a_number_that_is_not_finite_is_refused_before_any_motion(bad):
    with pytest.raises(ValidationError, match="finite number"):
        SE2Pose(x_m=bad, y_m=0.0, yaw_rad=0.0)
    # a request built without validation (an in-process caller) still meets the workspace check
    request = _request().model_copy(update={"object_pose": SE2Pose.model_construct(x_m=bad, y_m=0.0, yaw_rad=0.0)})
    arm = KinematicArm()
    result = PushExecutor(arm, CELL, CFG).execute(request)
    assert not result.ok and "outside the table's workspace" in result.reason
    assert arm.moves == []


def test_unreachable_ik_found_while_in_transit_refuses_from_the_safe_pose():
    arm = KinematicArm(unreachable=[CFG.push_height_m])
    result = PushExecutor(arm, CELL, CFG).execute(_request())
    assert not result.ok and "no inverse kinematics for start, target" in result.reason
    assert all(p[2] >= CFG.transit_height_m - 1e-9 for p, _ in arm.moves), "never went down to the box"


def test_a_protective_stop_is_reported_released_and_the_arm_lifted():
    arm, events = KinematicArm(stop_after_moves=2), []
    result = PushExecutor(arm, CELL, CFG, lambda e, m, f: events.append(e)).execute(_request())
    assert not result.ok and "protective stop" in result.reason
    assert arm.unlocked == 1
    assert events[-1] == "push_failed"
    assert arm.moves[-1][0][2] == CFG.transit_height_m


def test_a_failed_move_clear_of_the_view_leaves_the_push_valid():
    arm, events = KinematicArm(stop_after_moves=4), []  # the 5th move (clear of the view) is refused
    result = PushExecutor(arm, CELL, CFG, lambda e, m, f: events.append(e)).execute(_request(y=0.05))
    assert result.ok, result.reason
    assert "view_not_cleared" in events and events[-1] == "push_finished"
    assert arm.unlocked == 1  # the protective stop was released: the arm is safe where it is


def test_a_contact_the_watch_missed_is_a_missing_contact_snapshot_not_a_lost_before():
    class EndsAtOnce(KinematicArm):
        def watch(self):  # the motion's end arrives before any state past the approach point
            reading = self.read()
            self.pose, self._async_to = list(self._async_to or self.pose), None
            return reading, True

    arm = EndsAtOnce()
    request = _request().model_copy(update={"snapshots": True, "view_clear": False})
    result = PushExecutor(arm, CELL, CFG, snapshot=lambda moment: 7).execute(request)
    assert result.ok and result.contact_ns is None
    assert result.snapshot_seqs == (7, -1)


@pytest.mark.parametrize("move", [1, 3])
def test_a_program_stopped_by_the_controller_mid_motion_fails_the_push_at_once(move):
    """A stopped program never signals the motion done: the push fails on the reading, not after the motion
    timeout (60 s)."""
    arm = KinematicArm()
    arm.stop_program_at_move = move  # 1: the transit, 3: the push itself
    result = PushExecutor(arm, CELL, CFG).execute(_request().model_copy(update={"view_clear": False}))
    assert not result.ok and "the controller stopped the control script during" in result.reason, result.reason
