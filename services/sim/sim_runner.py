"""Runs the cell: the physics thread (servo, control script, contacts, pacing to the real-time factor), the
RTDE servers and the camera renderer, and the requests the bus node forwards (reset the box, render now)."""

from __future__ import annotations

import logging
import math
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from lab_config.cell import CellConfig
from protocols.messages import CameraFrameHeader
from protocols.se2 import SE2Pose
from services.sim import ur_kinematics as kin
from services.sim.camera_renderer import CameraRenderer
from services.sim.cell_errors import CellErrors, draw_errors
from services.sim.config import SimConfig
from services.sim.controller import SimController
from services.sim.physics import CellPhysics
from services.sim.rtde_server import ControllerIdentity, RtdeServer

log = logging.getLogger("pushlab.sim")

#: the most wall time the physics makes up when it fell behind its pace (a stall, a slow host); beyond it the pace
#: goes on from where it is, so sim time never runs in bursts faster than the real-time factor asks
MAX_CATCH_UP_S = 0.05
#: a bound on the camera renderer's start-up (GL context, lens maps): 0.6-1.0 s measured on this 2-core host
RENDERER_START_TIMEOUT_S = 120.0


@dataclass
class SimStats:
    steps: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    resets: int = 0
    protective_stops: int = 0
    behind_s: float = 0.0  # wall time the physics fell behind its pace and did not make up (a slow host)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else 0.0


@dataclass(frozen=True)
class SimStatus:
    sim_time_s: float
    real_time_factor: float
    resets: int
    protective_stops: int
    max_rtde_gap_s: float
    rtde_protocol_errors: int
    arm_steady: bool
    renderer_error: BaseException | None
    behind_s: float = 0.0

    def summary(self) -> str:
        return (
            f"t={self.sim_time_s:.1f} s, rtf {self.real_time_factor:.2f}, behind {self.behind_s:.2f} s, "
            f"resets {self.resets}, "
            f"protective stops {self.protective_stops}, max RTDE gap {self.max_rtde_gap_s * 1000:.0f} ms, "
            f"RTDE connections closed for protocol errors {self.rtde_protocol_errors}"
        )


def controller_identity(cfg: SimConfig) -> ControllerIdentity:
    major, minor, bugfix, build = (int(v) for v in cfg.rtde.controller_version.split("."))
    return ControllerIdentity((major, minor, bugfix, build))


class SimRunner:
    def __init__(
        self,
        cell: CellConfig,
        cfg: SimConfig,
        publish_frame: Callable[[CameraFrameHeader, bytes], None],
        on_event: Callable[[str, str], None] = lambda event, message: None,
        on_contact: Callable[[str, str, tuple[float, float], SE2Pose], None] = lambda kind, geom, point, box: None,
        errors: CellErrors | None = None,
        serve_rtde: bool = True,
    ) -> None:
        self.cell, self.cfg = cell, cfg
        self.errors = errors if errors is not None else draw_errors(cfg.errors, len(cell.tags.bundle_tag_ids))
        self._assets = tempfile.TemporaryDirectory(prefix="pushlab-sim-")
        self.physics = CellPhysics(cell, cfg, self.errors, Path(self._assets.name))
        self.dh = kin.MODELS[cell.robot.model]
        r = cell.robot
        self.controller = SimController(
            self.dh,
            np.array(r.home_joint_positions_rad),
            r.joint_limit_rad,
            watchdog_decel_rad_s2=cfg.rtde.watchdog_decel_rad_s2,
            stop_on_client_disconnect=cfg.rtde.stop_on_client_disconnect,
        )
        self.controller.on_watchdog = lambda why: on_event("rtde_watchdog", f"{why}: arm stopped")
        self.identity = controller_identity(cfg)
        self.control_period_s = 1.0 / self.identity.stream_hz_default
        self.on_event = on_event
        self.on_contact = on_contact
        self._pusher_touching = False
        self._box_on_obstacle = False
        self._ticks = 0
        #: other arm parts can come near the box only while the pusher tip is lower than this (tool down)
        self._near_box_height_m = cell.box.height_m + 0.15
        self._arm_touching: set[str] = set()
        self.renderer = CameraRenderer(cfg, self.physics.model, publish_frame)
        self.controller.on_unlock = self._grant_release_grace
        ports = (cfg.rtde.rtde_port, cfg.rtde.dashboard_port, cfg.rtde.script_port)
        self.server = RtdeServer(cfg.rtde.host, ports, self.identity, self.controller) if serve_rtde else None
        if self.server is not None:
            self.controller.inputs_in_flight = self.server.inputs_in_flight
        self.stats = SimStats()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._pending_reset: SE2Pose | None = None
        self._reset_done = threading.Condition(self._lock)
        #: after a protective stop is released, the arm-world contacts present then are excused until each has ended
        #: once (the arm moves away from what it touched however long the client takes to send the move; a real
        #: UR does not stop again an arm resting where it stopped); a new contact stops it as ever
        self._release_pending = False
        self._excused: set[str] = set()
        self._thread = threading.Thread(target=self._physics_loop, name="physics", daemon=True)
        #: a client's command wakes an idle cell at once (its next control cycle sees it, not one 8 ms away)
        self._wake = threading.Event()
        self.controller.registers.on_input = self._wake.set

    # --- lifecycle ------------------------------------------------------------------------------------
    def start(self) -> None:
        """The camera first, then the RTDE server and the physics: a client that connects meets a steady stream."""
        self.renderer.start()
        self.renderer.wait_set_up(RENDERER_START_TIMEOUT_S)
        if self.server is not None:
            self.server.start()
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        if self.server is not None:
            self.server.close()
        self.renderer.close()
        self._assets.cleanup()

    # --- requests from the bus node (any thread) ----------------------------------------------------------
    def reset_object(self, pose: SE2Pose, timeout_s: float = 5.0) -> int:
        with self._lock:
            self._pending_reset = pose
            if not self._reset_done.wait_for(lambda: self._pending_reset is None, timeout_s):
                raise TimeoutError("the physics loop did not apply the reset")
            return self.stats.resets

    def request_frame(self, timeout_s: float = 5.0) -> tuple[int, int]:
        done = threading.Event()
        while True:
            with self._lock:
                queued = self.renderer.request(self.physics.data, time.time_ns(), done)
            if queued:
                break
            time.sleep(0.01)
        if not done.wait(timeout_s):
            raise TimeoutError("the camera did not render in time")
        return self.renderer.last_frame

    def place_board(
        self, visible: bool, position_m: tuple[float, float, float], rotation_rad: tuple[float, float, float]
    ) -> None:
        """Show the calibration chessboard (held by a simulated person) at a pose, or put it away."""
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(
            quat, np.array(rotation_rad) / (np.linalg.norm(rotation_rad) or 1.0), float(np.linalg.norm(rotation_rad))
        )
        with self._lock:
            d = self.physics.data
            d.mocap_pos[0] = position_m if visible else (0.0, 0.0, -2.0)
            d.mocap_quat[0] = quat if visible else (1.0, 0.0, 0.0, 0.0)

    def place_obstacles(self, on_table: bool) -> int:
        """The cell's obstacles on the table or off it (a simulated person); returns how many there are."""
        with self._lock:
            self.physics.place_obstacles(on_table)
            return len(self.physics.cell.obstacles)

    def box_pose(self) -> SE2Pose:
        with self._lock:
            return self.physics.box_pose()

    def status(self) -> SimStatus:
        """How the cell is doing, for the heartbeat and the ground-truth stream."""
        s = self.stats
        return SimStatus(
            sim_time_s=s.sim_time_s,
            real_time_factor=s.real_time_factor,
            behind_s=s.behind_s,
            resets=s.resets,
            protective_stops=s.protective_stops,
            max_rtde_gap_s=self.server.stats.max_stream_gap_s if self.server is not None else 0.0,
            rtde_protocol_errors=self.server.stats.protocol_errors if self.server is not None else 0,
            arm_steady=self.controller.steady,
            renderer_error=self.renderer.error,
        )

    # --- the physics thread ---------------------------------------------------------------------------
    def _grant_release_grace(self) -> None:
        self._release_pending = True  # the physics thread takes the contacts present at its next control tick

    def _physics_loop(self) -> None:
        dt = self.cfg.physics_timestep_s
        steps_per_cycle = max(1, round(self.control_period_s / dt))
        frame_period = 1.0 / self.cfg.camera.frame_rate_hz if self.cfg.camera.frame_rate_hz > 0 else math.inf
        next_frame = 0.0
        rtf = self.cfg.real_time_factor_ratio
        wall0, sim0 = time.monotonic(), self.physics.time_s
        paced_wall, paced_sim = wall0, sim0  # pacing restarts where the speed changes (flat out <-> idle)
        was_idle = idle = False
        try:
            while not self._stop.is_set():
                with self._lock:  # one control period at a time: the controller's tick, then its physics steps
                    self._apply_reset()
                    for k in range(steps_per_cycle):
                        self._step(dt, k == 0, steps_per_cycle)
                    t = self.physics.time_s
                    now = time.monotonic()
                    if now >= next_frame:  # the camera streams on the wall clock, as a device does
                        self.renderer.request(self.physics.data, time.time_ns())
                        next_frame = now + frame_period
                    idle = rtf <= 0 and self.controller.steady and self._pending_reset is None
                self.stats.sim_time_s = t - sim0
                self.stats.wall_time_s = now - wall0
                if idle != was_idle:
                    paced_wall, paced_sim, was_idle = now, t, idle
                # flat out (rtf 0) only while the arm moves: an idle cell runs at real time and leaves the CPU
                # to the processes that are waiting on it (camera, explorer)
                pace = rtf if rtf > 0 else (1.0 if idle else 0.0)
                if pace > 0:
                    ahead = (t - paced_sim) / pace - (now - paced_wall)
                    if ahead < -MAX_CATCH_UP_S:  # behind: go on from here, no burst faster than the pace
                        self.stats.behind_s -= ahead
                        paced_wall, paced_sim = now, t
                    elif ahead > 0.0005:
                        if not idle:
                            time.sleep(ahead)
                        elif self._wake.wait(ahead):  # a command arrived: on to its control cycle now
                            self._wake.clear()
                            paced_wall, paced_sim = time.monotonic(), t - self.control_period_s
        except Exception:
            log.exception("physics loop failed")
            raise

    def _step(self, dt: float, control_tick: bool, steps_per_tick: int) -> None:
        ph, ctl = self.physics, self.controller
        q_target = ctl.cycle(dt, ph.arm_q(), ph.arm_qd(), control_tick, steps_per_tick)
        ph.step(q_target, ctl.arm.qd if not ctl.protective_stop else np.zeros(6))
        self.stats.steps += 1
        if not control_tick:
            return  # contacts are checked once per control period, as a real controller's safety system does
        self._watch_box_contacts()
        hits = set(ph.contacts.arm_collisions())
        if self._release_pending:
            self._excused, self._release_pending = set(hits), False
        self._excused &= hits  # excused until it ends once
        new = hits - self._excused
        if new and not ctl.protective_stop:
            ctl.trigger_protective_stop(", ".join(sorted(new)))
            self.stats.protective_stops += 1
            self.on_event("protective_stop", f"arm touched the world: {', '.join(sorted(new))}")

    def _watch_box_contacts(self) -> None:
        """Evaluation: where the pusher starts touching the box (each control period: 8 ms, 0.16 mm of a 2 cm/s
        push), when the box starts touching an obstacle (a plan that hit one), and any other arm part near it
        (every 3rd period while the tip is low, with a 2 mm margin)."""
        ph = self.physics
        touching = ph.contacts.pusher_box_contact()
        if touching and not self._pusher_touching:
            point = ph.contacts.pusher_box_contact_point()
            if point is not None:
                self.on_contact("pusher_box", "pusher", point, ph.box_pose())
        self._pusher_touching = touching
        on_obstacle = ph.contacts.box_obstacle_contact()
        if on_obstacle and not self._box_on_obstacle:
            self.on_contact("box_obstacle", "obstacle", (0.0, 0.0), ph.box_pose())
        self._box_on_obstacle = on_obstacle
        self._ticks += 1
        if self._ticks % 3 == 0 and ph.contacts.pusher_tip_height_m() < self._near_box_height_m:
            near = set(ph.contacts.arm_box_contacts(margin_m=0.002))
            for geom in near - self._arm_touching:
                self.on_contact("arm_box", geom, (0.0, 0.0), ph.box_pose())
            self._arm_touching = near

    def _apply_reset(self) -> None:
        if self._pending_reset is None:
            return
        self.physics.reset_box(self._pending_reset)
        self.stats.resets += 1
        p = self._pending_reset
        self.on_event(
            "object_reset",
            f"box put back at x {p.x_m:.3f} y {p.y_m:.3f} yaw {p.yaw_rad:.3f} (reset #{self.stats.resets})",
        )
        self._pending_reset = None
        self._reset_done.notify_all()
