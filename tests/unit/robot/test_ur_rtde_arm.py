"""UrRtdeArm's judgement of the RTDE link, with ur_rtde's two interfaces replaced by stand-ins: a stream whose
timestamp stops is refused on read and reopened by `ensure_connected`, even while ur_rtde still says connected
(its receive thread dies on a controller that vanished and leaves the flag set)."""

from __future__ import annotations

from typing import ClassVar

import pytest

from services.robot import ur_rtde_arm
from services.robot.ur_rtde_arm import STREAM_STALL_S, UrRtdeArm


class Clock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def monotonic(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.now_s += seconds


class Receive:
    opened: ClassVar[list[Receive]] = []

    def __init__(self, host: str, frequency_hz: float) -> None:
        self.stamp_s = 0.0
        self.closed = False
        Receive.opened.append(self)

    def isConnected(self) -> bool:  # ur_rtde's method names throughout
        return True  # ur_rtde's flag, even for a dead stream

    def getTimestamp(self) -> float:
        return self.stamp_s

    def getActualQ(self) -> list[float]:
        return [0.0] * 6

    getActualQd = getActualQ
    getActualTCPPose = getActualQ

    def getRobotMode(self) -> int:
        return 7

    def getSafetyMode(self) -> int:
        return 1

    def isProtectiveStopped(self) -> bool:
        return False

    def getRuntimeState(self) -> int:
        return 2

    def disconnect(self) -> None:
        self.closed = True


class Control:
    def __init__(self, host: str, frequency_hz: float) -> None:
        self.closed = False

    def isConnected(self) -> bool:
        return not self.closed

    def isProgramRunning(self) -> bool:
        return True

    def setTcp(self, offset: list[float]) -> bool:
        return True

    def stopScript(self) -> None:
        pass

    def disconnect(self) -> None:
        self.closed = True


@pytest.fixture
def clock(monkeypatch) -> Clock:
    clock = Clock()
    Receive.opened = []
    monkeypatch.setattr(ur_rtde_arm, "time", clock)
    monkeypatch.setattr(ur_rtde_arm.rtde_receive, "RTDEReceiveInterface", Receive)
    monkeypatch.setattr(ur_rtde_arm.rtde_control, "RTDEControlInterface", Control)
    return clock


def test_a_moving_stream_keeps_its_connection(clock):
    arm = UrRtdeArm("127.0.0.1", [0.0] * 6)
    arm.connect()
    for _ in range(5):
        Receive.opened[-1].stamp_s += 0.008
        clock.sleep(0.5)
        arm.ensure_connected()
        assert arm.read().robot_mode == 7
    assert len(Receive.opened) == 1


def test_a_stalled_stream_is_refused_on_read_and_reopened_by_ensure_connected(clock):
    arm = UrRtdeArm("127.0.0.1", [0.0] * 6)
    arm.connect()
    first = Receive.opened[-1]
    arm.read()
    clock.sleep(STREAM_STALL_S + 0.5)  # the timestamp stands still: the controller went away under the client
    with pytest.raises(ConnectionError, match=r"stream from 127\.0\.0\.1 stalled \(1\.5 s\)"):
        arm.read()
    arm.ensure_connected()
    assert first.closed and len(Receive.opened) == 2, "the dead link was not replaced"
    Receive.opened[-1].stamp_s = 0.008
    assert arm.read().program_running


def test_a_stall_shorter_than_the_limit_is_not_one(clock):
    arm = UrRtdeArm("127.0.0.1", [0.0] * 6)
    arm.connect()
    arm.read()
    clock.sleep(STREAM_STALL_S / 2)
    arm.ensure_connected()
    arm.read()
    assert len(Receive.opened) == 1
