"""The hardware boundary of the robot service: what it needs from an arm. `UrRtdeArm` implements it with
ur_rtde for a real UR or the sim; tests may implement it to isolate the push logic."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class ArmReading:
    """One read of the arm's state (robot base frame)."""

    joint_positions_rad: tuple[float, ...]
    joint_velocities_rad_s: tuple[float, ...]
    tcp_pose: tuple[float, ...]
    robot_mode: int
    safety_mode: int
    protective_stop: bool
    program_running: bool


class ArmConnection(Protocol):
    def connect(self) -> None:
        """Open the connections; raises ConnectionError naming the address when the arm cannot be reached."""

    def close(self) -> None: ...

    def ensure_connected(self) -> None:
        """Reconnect what dropped (control and receive); raises ConnectionError if it cannot."""

    def read(self) -> ArmReading:
        """The latest state; blocks for at most one control period."""

    def move_l(self, pose: list[float], speed_m_s: float, accel_m_s2: float, asynchronous: bool = False) -> bool:
        """Straight-line move of the TCP; False if the controller refused or stopped it."""

    def motion_done(self) -> bool:
        """True when no (asynchronous) motion is running."""

    def watch(self) -> tuple[ArmReading, bool]:
        """`read()` and `motion_done()` in one call, what a loop watching a motion polls: it may wait (briefly:
        a couple of stream periods) for a state newer than the last watch's, so the loop needs no sleep."""

    def ik_has_solution(self, pose: list[float]) -> bool: ...

    def stop(self, decel_m_s2: float) -> None: ...

    def unlock_protective_stop(self) -> bool: ...
