"""The robot service's judgement of each arm reading (`services/robot/arm_watch.py`): the state it publishes, its
health, and one event per change, never one per reading; NaN from a controller publishes nothing."""

from __future__ import annotations

import math

from services.robot.arm_connection import ArmReading
from services.robot.arm_watch import ArmWatch


def _reading(stopped: bool = False, x_m: float = 0.3) -> ArmReading:
    return ArmReading(
        joint_positions_rad=(0.0, -1.57, 1.57, -1.57, -1.57, 0.0), joint_velocities_rad_s=(0.0,) * 6,
        tcp_pose=(x_m, 0.1, 0.2, 0.0, 3.14, 0.0), robot_mode=7, safety_mode=1 if not stopped else 3,
        protective_stop=stopped, program_running=True,
    )  # fmt: skip


def test_a_good_reading_is_published_and_ok():
    v = ArmWatch("127.0.0.2").read(_reading())
    assert v.health == "ok" and v.detail == "arm at 127.0.0.2" and not v.events
    assert v.state is not None and v.state.tcp_pose.x_m == 0.3 and not v.state.protective_stop


def test_a_protective_stop_is_one_event_when_it_starts_and_one_when_it_ends():
    watch = ArmWatch("a")
    started = watch.read(_reading(stopped=True))
    assert started.health == "degraded" and started.detail == "protective stop"
    assert [e[1] for e in started.events] == ["protective_stop"] and started.events[0][0] == "warning"
    assert not watch.read(_reading(stopped=True)).events
    released = watch.read(_reading())
    assert [e[1] for e in released.events] == ["protective_stop_released"] and released.health == "ok"


def test_a_lost_arm_is_one_event_and_its_return_says_how_long():
    watch = ArmWatch("a")
    first = watch.lost("connection refused", now_s=10.0)
    assert first.health == "degraded" and [e[1] for e in first.events] == ["arm_lost"]
    assert not watch.lost("connection refused", now_s=11.0).events
    back = watch.read(_reading(), now_s=13.5)
    assert [e[1:] for e in back.events] == [("arm_back", "arm at a after 3.5 s")] and back.health == "ok"


def test_nan_from_the_controller_publishes_nothing_and_degrades():
    v = ArmWatch("a").read(_reading(x_m=math.nan))
    assert v.state is None and v.health == "degraded" and "impossible state" in v.detail
