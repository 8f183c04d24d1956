"""What each arm reading means for the robot service, pure: the ArmState message it publishes, its health, and
the events of a change (arm lost and back, protective stop and its release). A controller reporting NaN or
impossible numbers publishes nothing and says so."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

from protocols.messages import ArmState
from services.robot.arm_connection import ArmReading

POSE_FIELDS = ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad")


def arm_state(reading: ArmReading) -> ArmState:
    """The reading as the bus message; ValueError naming the field when a number is not one the arm can have."""
    return ArmState.model_validate(
        {
            "joint_positions_rad": list(reading.joint_positions_rad),
            "joint_velocities_rad_s": list(reading.joint_velocities_rad_s),
            "tcp_pose": dict(zip(POSE_FIELDS, reading.tcp_pose, strict=True)),
            "robot_mode": reading.robot_mode,
            "safety_mode": reading.safety_mode,
            "protective_stop": reading.protective_stop,
            "program_running": reading.program_running,
        },
        strict=False,
    )


Level = Literal["info", "warning"]
Event = tuple[Level, str, str]  # (level, event, message)


@dataclass
class Verdict:
    health: Literal["ok", "degraded"]
    detail: str
    state: ArmState | None = None  # what to publish, if anything
    events: list[Event] = field(default_factory=list)


@dataclass
class ArmWatch:
    arm_host: str
    was_stopped: bool = False
    lost_since_s: float | None = None

    def lost(self, reason: str, now_s: float | None = None) -> Verdict:
        """The arm could not be read: degraded; `arm_lost` once, when it goes."""
        verdict = Verdict("degraded", reason)
        if self.lost_since_s is None:
            self.lost_since_s = time.monotonic() if now_s is None else now_s
            verdict.events.append(("warning", "arm_lost", reason[:300]))
        return verdict

    def read(self, reading: ArmReading, now_s: float | None = None) -> Verdict:
        """A reading: `arm_back` after a loss, the state to publish, a protective stop's start or release."""
        now_s = time.monotonic() if now_s is None else now_s
        events: list[Event] = []
        if self.lost_since_s is not None:
            events.append(("info", "arm_back", f"arm at {self.arm_host} after {now_s - self.lost_since_s:.1f} s"))
            self.lost_since_s = None
        try:
            state = arm_state(reading)
        except ValueError as exc:
            return Verdict("degraded", f"the arm reported an impossible state: {exc}"[:300], None, events)
        stopped = reading.protective_stop
        if stopped != self.was_stopped:
            name = "protective_stop" if stopped else "protective_stop_released"
            events.append(("warning" if stopped else "info", name, f"arm at {self.arm_host}"))
            self.was_stopped = stopped
        detail = "protective stop" if stopped else f"arm at {self.arm_host}"
        return Verdict("degraded" if stopped else "ok", detail, state, events)
