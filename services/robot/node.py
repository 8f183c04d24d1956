"""Robot bus wiring: arm state out at a fixed rate, push requests served one at a time, events out. Three steps:
connect to the arm, serve pushes and parks, publish its state until stopped (`arm_watch.py` judges each reading)."""

from __future__ import annotations

import logging
import threading

from protocols import topics
from protocols.bus import BusError
from protocols.messages import FrameRequest, ParkReply, ParkRequest, PushRequest, PushResult
from services.robot.arm_watch import ArmWatch
from services.robot.config import RobotConfig
from services.robot.isolated_arm import IsolatedArm
from services.robot.push_executor import PushExecutor, PushRefused
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.robot")


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, RobotConfig)
    arm = connect(node, config)
    if arm is None:
        return
    busy = threading.Lock()  # one motion at a time: a push, a park, or a reconnect
    try:
        serve(node, arm, config, busy)
        node.ready(f"arm at {config.arm_host}")
        publish_states(node, arm, config, busy)
    finally:
        with busy:
            arm.close()


def connect(node: ServiceNode, config: RobotConfig) -> IsolatedArm | None:
    """The arm, connected; retried every reconnect period while degraded. None when stopped before it came."""
    cell = node.lab.cell
    arm = IsolatedArm(
        config.arm_host,
        list(cell.robot.tcp_offset),
        config.rtde_frequency_hz,
        call_timeout_s=config.arm_call_timeout_s,
        connect_timeout_s=config.arm_connect_timeout_s,
        watchdog_min_frequency_hz=config.arm_watchdog_min_frequency_hz,
        watchdog_kick_hz=config.arm_watchdog_kick_hz,
    )
    while True:
        try:
            arm.connect()
            return arm
        except ConnectionError as exc:
            node.set_health("degraded", str(exc))
            log.warning("%s; retrying in %.1f s", exc, config.reconnect_period_s)
            if node.stop.wait(config.reconnect_period_s):
                return None


def serve(node: ServiceNode, arm: IsolatedArm, config: RobotConfig, busy: threading.Lock) -> None:
    """The execute_push and park_arm queryables, one motion at a time."""

    def snapshot(moment: str) -> int | None:
        """Trigger a camera frame now (the sim renders the cell as it is); its seq, or None if none came."""
        try:
            return node.bus.query(topics.RENDER_FRAME, FrameRequest(purpose=f"snapshot {moment}"), timeout_s=2.0).seq
        except BusError as exc:
            log.warning("no %s snapshot: %s", moment, exc)
            return None

    def on_event(event: str, message: str, fields: dict) -> None:
        node.event("warning" if event == "push_failed" else "info", event, message, **fields)

    executor = PushExecutor(arm, node.lab.cell, config, on_event, snapshot)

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

    node.bus.serve(topics.EXECUTE_PUSH, execute, workers=1)
    node.bus.serve(topics.PARK_ARM, park, workers=1)


def publish_states(node: ServiceNode, arm: IsolatedArm, config: RobotConfig, busy: threading.Lock) -> None:
    """Arm state at its rate until stopped; health and events from what each reading says (`ArmWatch`)."""
    states = node.bus.publisher(topics.ARM_STATE)
    watch = ArmWatch(config.arm_host)
    period = 1.0 / config.arm_state_rate_hz
    wait_s = period
    while not node.stop.wait(wait_s):
        try:
            if not busy.locked():
                arm.ensure_connected()
            reading = arm.read()
        except (ConnectionError, RuntimeError) as exc:
            verdict = watch.lost(str(exc))
            wait_s = config.reconnect_period_s
        else:
            verdict = watch.read(reading)
            wait_s = period
        for level, event, message in verdict.events:
            node.event(level, event, message)
        if verdict.state is not None:
            states.put(verdict.state)
        node.set_health(verdict.health, verdict.detail)
