"""Executes one push request on an ArmConnection: checks, optimistic pre-planning during the transit (thesis
4.1.2), Start -> Target -> Retreat (thesis 4.1.1), then to a rest point where the arm cannot hide the box from
the camera; camera triggers at Start and at contact (the snapshots of 4.1.2); events at start / contact / end /
failure. No bus code: the snapshot trigger is a callable."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

from lab_config.cell import CellConfig
from protocols.messages import PushRequest, PushResult, now_ns
from services.robot.arm_connection import ArmConnection, ArmReading
from services.robot.camera_view import rest_choices
from services.robot.config import RobotConfig
from services.robot.push_path import (
    Point,
    PushWaypoints,
    base_to_table,
    progress_along,
    push_waypoints,
    table_to_base,
    workspace_problems,
)

log = logging.getLogger("pushlab.robot.push")
POLL_S = 0.001  # between watches; `watch` itself waits for the stream's next state (ur_rtde_arm.py)
SNAPSHOT_WAIT_S = 3.0
SNAPSHOT_TRIGGERS = ("before", "contact")


class PushRefused(Exception):
    """The push cannot be executed; the arm is left in a safe pose."""


@dataclass
class PushExecutor:
    arm: ArmConnection
    cell: CellConfig
    cfg: RobotConfig
    on_event: Callable[[str, str, dict[str, str]], None] = lambda event, message, fields: None
    #: triggers a camera frame for a snapshot ("before", "contact") and returns its seq, or None if it failed
    snapshot: Callable[[str], int | None] = lambda moment: None

    def __post_init__(self) -> None:
        self._triggers = ThreadPoolExecutor(max_workers=2, thread_name_prefix="snapshot")

    def execute(self, request: PushRequest) -> PushResult:
        started = now_ns()
        contact_ns: int | None = None
        self._snapshots: list[Future[int | None]] = []
        try:
            wp = push_waypoints(request.object_pose, request.push, self.cell, self.cfg)
            problems = workspace_problems(wp, self.cell, self.cfg)
            if problems:
                raise PushRefused("; ".join(problems))
            self.arm.ensure_connected()
            reading = self.arm.read()
            if reading.protective_stop:
                raise PushRefused("the arm is protectively stopped")
            self._transit_with_preplanning(wp)
            self._move(wp.start, self.cfg.transit_speed_m_s, "descend to Start")
            self._take_snapshot(request, "before")  # the arm stands at Start
            self.on_event("push_started", f"push {request.request_id} at Start", {"request_id": request.request_id})
            contact_ns = self._push_through(wp, request)
            self._move(wp.retreat, self.cfg.transit_speed_m_s, "retreat")
            if request.view_clear:
                self._clear_the_view(wp, request)
            self.on_event("push_finished", f"push {request.request_id} done", {"request_id": request.request_id})
            return PushResult(
                request_id=request.request_id,
                ok=True,
                started_ns=started,
                contact_ns=contact_ns,
                finished_ns=now_ns(),
                snapshot_seqs=self._snapshot_seqs(),
            )
        except (PushRefused, ConnectionError) as exc:
            reason = str(exc)
            log.warning("push %s failed: %s", request.request_id, reason)
            self.on_event("push_failed", reason, {"request_id": request.request_id})
            self._make_safe()
            return PushResult(
                request_id=request.request_id,
                ok=False,
                reason=reason,
                started_ns=started,
                contact_ns=contact_ns,
                finished_ns=now_ns(),
                snapshot_seqs=self._snapshot_seqs(),
            )

    def park(self) -> None:
        """Lift to transit height and move to the park point (beside the base, clear of the camera's view)."""
        self.arm.ensure_connected()
        if self.arm.read().protective_stop:
            raise PushRefused("the arm is protectively stopped")
        here = base_to_table(self.arm.read().tcp_pose, self.cell)
        if here[2] < self.cfg.transit_height_m - 0.005:
            self._move((here[0], here[1], self.cfg.transit_height_m), self.cfg.transit_speed_m_s, "lift to transit")
        self._move(self.cfg.park_point_m, self.cfg.transit_speed_m_s, "park")

    # --- steps --------------------------------------------------------------------------------------
    def _transit_with_preplanning(self, wp: PushWaypoints) -> None:
        """Up to transit height, then over to above Start (async); check the push's IK while moving."""
        here = base_to_table(self.arm.read().tcp_pose, self.cell)
        if here[2] < self.cfg.transit_height_m - 0.005:
            self._move((here[0], here[1], self.cfg.transit_height_m), self.cfg.transit_speed_m_s, "lift to transit")
        pose = table_to_base(wp.above_start, self.cell)
        if not self.arm.move_l(pose, self.cfg.transit_speed_m_s, self.cfg.accel_m_s2, asynchronous=True):
            raise PushRefused(self._why("transit above Start"))
        unreachable = [
            name
            for name in ("start", "target", "retreat")
            if not self.arm.ik_has_solution(table_to_base(getattr(wp, name), self.cell))
        ]
        self._wait_motion("transit above Start")
        if unreachable:
            raise PushRefused(f"no inverse kinematics for {', '.join(unreachable)}")

    def _take_snapshot(self, request: PushRequest, moment: str) -> None:
        """Trigger a frame without waiting for it: the sim copies the cell's state when the trigger arrives, well
        before the next motion command takes effect, and the arm goes on meanwhile."""
        if request.snapshots:
            self._snapshots.append(self._triggers.submit(self.snapshot, moment))

    def _snapshot_seqs(self) -> tuple[int, ...]:
        """One seq per moment of the request's snapshots (Start, contact): -1 for a trigger that failed, and for
        a contact the watch did not see (a push can end between two polls when the stream's packets of the
        motion's end and of the arm's state come apart)."""
        seqs = []
        for future in self._snapshots:
            try:
                seq = future.result(timeout=SNAPSHOT_WAIT_S)
            except Exception as exc:  # a trigger that failed (or timed out) is a missing snapshot, not a failed push
                log.warning("snapshot trigger: %s", exc)
                seq = None
            seqs.append(-1 if seq is None else seq)
        self._snapshots = []
        return tuple(seqs + [-1] * (len(SNAPSHOT_TRIGGERS) - len(seqs))) if seqs else ()

    def _clear_the_view(self, wp: PushWaypoints, request: PushRequest) -> None:
        """From above Start to the nearest rest point where the arm cannot hide the box's tag (judged at the pose
        the box had and that pose moved by the push). At retreat height the move clears the box. Candidates the
        controller has no inverse kinematics for are skipped; a move that fails anyway leaves the push valid (it
        is done): the arm is made safe where it is and the explorer parks it if the camera cannot see the box."""
        p = request.object_pose
        choices = rest_choices(wp.retreat, p, wp.direction_rad, request.push.distance_m, self.cell, self.cfg)
        if not choices:
            return  # the retreat point is clear of the view
        for rest in choices:
            if not self.arm.ik_has_solution(table_to_base(rest, self.cell)):
                continue
            try:
                self._move(rest, self.cfg.transit_speed_m_s, "move clear of the camera's view")
                return
            except PushRefused as exc:
                self.on_event(
                    "view_not_cleared", f"push {request.request_id}: {exc}", {"request_id": request.request_id}
                )
                self._make_safe()
                return
        self.on_event("view_not_cleared", f"push {request.request_id}: no reachable view-clear rest point", {})

    def _push_through(self, wp: PushWaypoints, request: PushRequest) -> int | None:
        request_id = request.request_id
        target = table_to_base(wp.target, self.cell)
        if not self.arm.move_l(target, self.cfg.push_speed_m_s, self.cfg.accel_m_s2, asynchronous=True):
            raise PushRefused(self._why("push"))
        contact_ns = None
        deadline = time.monotonic() + self.cfg.motion_timeout_s
        while True:
            reading, done = self.arm.watch()
            _check_running(reading, "the push")
            if (
                contact_ns is None
                and progress_along(base_to_table(reading.tcp_pose, self.cell), wp.start, wp.direction_rad)
                >= self.cfg.setback_m
            ):
                contact_ns = now_ns()
                self.on_event(
                    "push_contact",
                    f"push {request_id}: pusher at the approach point",
                    {"request_id": request_id, "stamp_ns": str(contact_ns)},
                )
                self._take_snapshot(request, "contact")
            if done:
                return contact_ns
            if time.monotonic() > deadline:
                self.arm.stop(2.0)
                raise PushRefused("the push did not finish in time")
            time.sleep(POLL_S)

    def _move(self, point: Point, speed: float, what: str) -> None:
        """One straight move, started asynchronously and watched: no arm call blocks for the length of a motion,
        so a lost arm is noticed within one call's deadline."""
        if not self.arm.move_l(table_to_base(point, self.cell), speed, self.cfg.accel_m_s2, asynchronous=True):
            raise PushRefused(self._why(what))
        self._wait_motion(what)

    def _wait_motion(self, what: str) -> None:
        deadline = time.monotonic() + self.cfg.motion_timeout_s
        while True:
            reading, done = self.arm.watch()
            if done:
                return
            _check_running(reading, what)
            if time.monotonic() > deadline:
                self.arm.stop(2.0)
                raise PushRefused(f"{what} did not finish in time")
            time.sleep(POLL_S)

    def _why(self, what: str) -> str:
        try:
            reading = self.arm.read()
        except Exception:  # the connection itself is gone
            return f"{what}: the arm connection failed"
        if reading.protective_stop:
            return f"{what}: protective stop"
        if not reading.program_running:
            return f"{what}: the control script stopped (unreachable or singular motion)"
        return f"{what}: refused by the controller"

    def _make_safe(self) -> None:
        """After a failure: release a protective stop (after the controller's delay) and lift straight up."""
        try:
            self.arm.ensure_connected()
            reading = self.arm.read()
            if reading.protective_stop:
                time.sleep(self.cfg.protective_stop_unlock_delay_s)
                if not self.arm.unlock_protective_stop():
                    return
                time.sleep(0.2)
            here = base_to_table(self.arm.read().tcp_pose, self.cell)
            if here[2] < self.cfg.transit_height_m:
                self._move((here[0], here[1], self.cfg.transit_height_m), self.cfg.transit_speed_m_s, "lift to safety")
        except (ConnectionError, PushRefused) as exc:
            log.error("could not make the arm safe: %s", exc)


def _check_running(reading: ArmReading, what: str) -> None:
    """A motion under way ends without its done signal when the controller stops: say why at once."""
    if reading.protective_stop:
        raise PushRefused(f"protective stop during {what}")
    if not reading.program_running:
        raise PushRefused(
            f"the controller stopped the control script during {what} (its RTDE watchdog, or a runtime error)"
        )
