"""Robot bus wiring: arm state out at a fixed rate, push requests served one at a time, events out."""

from __future__ import annotations

import logging
import threading
import time

from protocols import topics
from protocols.bus import BusError
from protocols.messages import ArmState, FrameRequest, ParkReply, ParkRequest, PushRequest, PushResult
from services.robot.config import RobotConfig
from services.robot.isolated_arm import IsolatedArm
from services.robot.push_executor import PushExecutor, PushRefused
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.robot")
POSE_FIELDS = ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad")


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, RobotConfig)
    cell = node.lab.cell
    arm = IsolatedArm(
        config.arm_host,
        list(cell.robot.tcp_offset),
        config.rtde_frequency_hz,
        call_timeout_s=config.arm_call_timeout_s,
        connect_timeout_s=config.arm_connect_timeout_s,
    )
    while True:
        try:
            arm.connect()
            break
        except ConnectionError as exc:
            node.set_health("degraded", str(exc))
            log.warning("%s; retrying in %.1f s", exc, config.reconnect_period_s)
            if node.stop.wait(config.reconnect_period_s):
                return

    def snapshot(moment: str) -> int | None:
        """Trigger a camera frame now (the sim renders the cell as it is); its seq, or None if none came."""
        try:
            return node.bus.query(topics.RENDER_FRAME, FrameRequest(purpose=f"snapshot {moment}"), timeout_s=2.0).seq
        except BusError as exc:
            log.warning("no %s snapshot: %s", moment, exc)
            return None

    executor = PushExecutor(
        arm,
        cell,
        config,
        lambda event, message, fields: node.event(
            "warning" if event == "push_failed" else "info", event, message, **fields
        ),
        snapshot,
    )
    busy = threading.Lock()

    def execute(request: PushRequest) -> PushResult:
        with busy:
            return executor.execute(request)

    def park(request: ParkRequest) -> ParkReply:
        with busy:
            try:
                executor.park()
            except (PushRefused, ConnectionError) as exc:
                node.event("warning", "park_failed", str(exc)[:300])
                return ParkReply(ok=False, reason=str(exc))
            node.event("info", "parked", request.reason or "on request")
            return ParkReply(ok=True)

    states = node.bus.publisher(topics.ARM_STATE)
    node.bus.serve(topics.EXECUTE_PUSH, execute, workers=1)
    node.bus.serve(topics.PARK_ARM, park, workers=1)
    node.ready(f"arm at {config.arm_host}")
    period = 1.0 / config.arm_state_rate_hz
    was_stopped = False
    lost_since: float | None = None
    wait_s = period
    try:
        while not node.stop.wait(wait_s):
            wait_s = period
            try:
                if not busy.locked():
                    arm.ensure_connected()
                reading = arm.read()
            except (ConnectionError, RuntimeError) as exc:
                if lost_since is None:
                    lost_since = time.monotonic()
                    node.event("warning", "arm_lost", str(exc)[:300])
                node.set_health("degraded", str(exc))
                wait_s = config.reconnect_period_s
                continue
            if lost_since is not None:
                node.event("info", "arm_back", f"arm at {config.arm_host} after {time.monotonic() - lost_since:.1f} s")
                lost_since = None
            try:
                state = ArmState.model_validate(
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
            except ValueError as exc:  # a controller reporting NaN or impossible numbers: say so, keep going
                node.set_health("degraded", f"the arm reported an impossible state: {exc}"[:300])
                continue
            states.put(state)
            if reading.protective_stop != was_stopped:
                node.event(
                    "warning" if reading.protective_stop else "info",
                    "protective_stop" if reading.protective_stop else "protective_stop_released",
                    f"arm at {config.arm_host}",
                )
                was_stopped = reading.protective_stop
            node.set_health(
                "ok" if not reading.protective_stop else "degraded",
                "protective stop" if reading.protective_stop else f"arm at {config.arm_host}",
            )
    finally:
        with busy:
            arm.close()
