"""One scripted push cycle (transit, push, retreat, 3 frames) driven through ur_rtde against the sim process,
next to the same cycle stepped and rendered in-process with no protocol, in the same run."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from lab_config.cell import CellConfig
from protocols import topics
from protocols.messages import FrameRequest, ResetObjectRequest
from protocols.se2 import SE2Pose, tool_down_pose_in_base
from services.runtime.service_processes import service_processes, sim_sections, throwaway_lab

ADDRESS = "127.0.0.9"
BOX_AT = SE2Pose.of(0.0, -0.05, 0.0)


@dataclass
class CycleTiming:
    mode: str
    seconds: list[float]

    @property
    def median_s(self) -> float:
        return float(np.median(self.seconds))


def _cycle(cell: CellConfig, move_l: Callable[[np.ndarray, float, float], None], frame: Callable[[], object]) -> float:
    """The timed push cycle: above Start, down, frame, to contact, frame, push through, retreat, frame."""
    from services.sim.scripted_push import TablePush

    y = BOX_AT.y_m - cell.box.width_m / 2 - cell.robot.pusher_radius_m
    push = TablePush(0.02, y, math.pi / 2, distance_m=0.03)
    above, start, target, retreat = push.waypoints_table()
    t0 = time.perf_counter()
    move_l(above, push.transit_speed_m_s, push.accel_m_s2)
    move_l(start, push.transit_speed_m_s, push.accel_m_s2)
    frame()
    move_l(np.array([push.contact_x_m, push.contact_y_m, push.height_m]), push.speed_m_s, push.accel_m_s2)
    frame()
    move_l(target, push.speed_m_s, push.accel_m_s2)
    move_l(retreat, push.transit_speed_m_s, push.accel_m_s2)
    frame()
    return time.perf_counter() - t0


@contextmanager
def in_process_cycle() -> Iterator[Callable[[], float]]:
    """A timed cycle stepped and rendered in this process, with no protocol between controller and physics. Each
    move ends as a moveL through ur_rtde does: when the controller's trajectory ends (no extra settle)."""
    from services.sim.cell_errors import draw_errors
    from services.sim.config import CameraSensorConfig, SimConfig
    from services.sim.rendered_cell import rendered_cell
    from services.sim.scripted_push import InProcessArm

    cell, sim = CellConfig(), SimConfig(camera=CameraSensorConfig(frame_rate_hz=0))
    with rendered_cell(cell, sim, draw_errors(sim.errors)) as rc:
        home = rc.physics.arm_q()

        def one() -> float:
            rc.reset_box(BOX_AT)
            arm = InProcessArm.for_cell(rc.physics)
            arm.move_j(home)
            return _cycle(cell, lambda p, v, a: arm.move_l(p, v, a, settle_s=0.0), rc.frame)

        yield one


@contextmanager
def rtde_cycle() -> Iterator[Callable[[], float]]:
    """The same cycle through the unmodified ur_rtde client and the bus, against the sim process (rtf 0)."""
    import rtde_control
    import rtde_receive

    cell = CellConfig()
    with (
        throwaway_lab("bench", sim_sections(ADDRESS, 0.0)) as (_, bus, cfg_path),
        service_processes(cfg_path, bus, "sim"),
    ):
        receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
        control = rtde_control.RTDEControlInterface(ADDRESS)
        control.setTcp(list(cell.robot.tcp_offset))
        home = receive.getActualQ()

        def frame() -> None:
            bus.query(topics.RENDER_FRAME, FrameRequest(purpose="bench"), timeout_s=30)

        def move_l(point: np.ndarray, speed: float, accel: float) -> None:
            pose = tool_down_pose_in_base(tuple(point), cell.robot.base_pose, cell.robot.base_height_m)
            if not control.moveL(pose, speed, accel):
                raise RuntimeError("moveL refused")

        def one() -> float:
            bus.query(topics.RESET_OBJECT, ResetObjectRequest(pose=BOX_AT), timeout_s=10)
            control.moveJ(home)
            return _cycle(cell, move_l, frame)

        try:
            yield one
        finally:
            control.stopScript()
            control.disconnect()
            receive.disconnect()


@dataclass
class Comparison:
    local: CycleTiming
    remote: CycleTiming

    @property
    def ratio(self) -> float:
        return self.remote.median_s / self.local.median_s

    def pair_ratios(self) -> list[float]:
        """Each interleaved pair's own ratio: the spread of the verdict's figure within the run."""
        return [r / loc for r, loc in zip(self.remote.seconds, self.local.seconds, strict=True)]


def interleaved_cycles(repeats: int, progress: Callable[[str], None] = lambda s: None) -> Comparison:
    """`repeats` cycles of each mode, interleaved ABBA (in-process, ur_rtde, ur_rtde, in-process, ...) so a slow
    stretch of the machine falls on both sides; one warm-up cycle of each first, not counted."""
    local = CycleTiming("in-process (no protocol)", [])
    remote = CycleTiming("through ur_rtde + bus (sim process, rtf 0)", [])
    with in_process_cycle() as run_local, rtde_cycle() as run_remote:
        run_local(), run_remote()  # warm-up: first frames, first trajectories, caches
        for i in range(repeats):
            order = (run_local, run_remote) if i % 2 == 0 else (run_remote, run_local)
            for run in order:
                (local if run is run_local else remote).seconds.append(run())
            progress(f"{i + 1}/{repeats} pairs")
    return Comparison(local, remote)
