"""One scripted push cycle (transit, push, retreat, 3 frames) driven through ur_rtde against the sim process,
next to the same cycle stepped and rendered in-process with no protocol, in the same run."""

from __future__ import annotations

import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols import topics
from protocols.messages import FrameRequest, ResetObjectRequest, SE2Pose
from services.bench.bench_lab import bench_lab, service_processes

ADDRESS = "127.0.0.9"
FACE_Y_M = -0.05 - 0.081 - 0.008  # box at y = -0.05, long side, pusher radius


@dataclass
class CycleTiming:
    mode: str
    seconds: list[float]

    @property
    def median_s(self) -> float:
        return float(np.median(self.seconds))


def _push():
    from services.sim.scripted_push import TablePush

    return TablePush(0.02, FACE_Y_M, math.pi / 2, distance_m=0.03)


def in_process_cycles(repeats: int) -> CycleTiming:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from services.sim import ur_kinematics as kin
    from services.sim.camera_renderer import CameraRenderer
    from services.sim.cell_errors import draw_errors
    from services.sim.config import BoxConfig, CameraConfig, SimConfig
    from services.sim.physics import CellPhysics
    from services.sim.scripted_push import InProcessArm
    from services.sim.world_xml import robot_base_in_table, tcp_offset

    cfg = SimConfig(box=BoxConfig(start_y_m=-0.05), camera=CameraConfig(frame_rate_hz=0))
    times = []
    with tempfile.TemporaryDirectory() as assets:
        physics = CellPhysics(cfg, draw_errors(cfg.errors), Path(assets))
        renderer = CameraRenderer(cfg, physics.model, lambda header, data: None)
        renderer.start()

        def frame() -> None:
            done = threading.Event()
            renderer.request(physics.data, time.time_ns(), done)
            done.wait(30)

        try:
            home = physics.arm_q()
            for _ in range(repeats):
                physics.reset_box(0.0, -0.05, 0.0)
                arm = InProcessArm(physics, kin.UR5, np.array(tcp_offset(cfg)), robot_base_in_table(cfg))
                arm.move_j(home)
                push = _push()
                above, start, target, retreat = push.waypoints_table()
                t0 = time.perf_counter()
                arm.move_l(above, push.transit_speed_m_s, push.accel_m_s2)
                arm.move_l(start, push.transit_speed_m_s, push.accel_m_s2)
                frame()
                arm.move_l(
                    np.array([push.contact_x_m, push.contact_y_m, push.height_m]),
                    push.speed_m_s,
                    push.accel_m_s2,
                )
                frame()
                arm.move_l(target, push.speed_m_s, push.accel_m_s2)
                arm.move_l(retreat, push.transit_speed_m_s, push.accel_m_s2)
                frame()
                times.append(time.perf_counter() - t0)
        finally:
            renderer.close()
    return CycleTiming("in-process (no protocol)", times)


def rtde_cycles(repeats: int) -> CycleTiming:
    import rtde_control
    import rtde_receive

    from services.sim.config import SimConfig
    from services.sim.scripted_push import table_to_base_pose
    from services.sim.world_xml import robot_base_in_table, tcp_offset

    cfg_sim = SimConfig()
    base = robot_base_in_table(cfg_sim)
    blocks = f"""
[services.sim]
real_time_factor_ratio = 0.0
[services.sim.rtde]
host = "{ADDRESS}"
[services.sim.box]
start_y_m = -0.05
[services.sim.camera]
frame_rate_hz = 0.0
"""
    with bench_lab("bench", blocks) as (_, bus, cfg_path), service_processes(cfg_path, bus, "sim"):
        receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
        control = rtde_control.RTDEControlInterface(ADDRESS)
        control.setTcp(list(tcp_offset(cfg_sim)))
        home = receive.getActualQ()
        times = []

        def frame() -> None:
            bus.query(topics.RENDER_FRAME, FrameRequest(purpose="bench"), timeout_s=30)

        def move_l(point: np.ndarray, speed: float, accel: float) -> None:
            if not control.moveL(list(table_to_base_pose(point, base)), speed, accel):
                raise RuntimeError("moveL refused")

        for _ in range(repeats):
            bus.query(
                topics.RESET_OBJECT,
                ResetObjectRequest(pose=SE2Pose(x_m=0.0, y_m=-0.05, yaw_rad=0.0)),
                timeout_s=10,
            )
            control.moveJ(home)
            push = _push()
            above, start, target, retreat = push.waypoints_table()
            t0 = time.perf_counter()
            move_l(above, push.transit_speed_m_s, push.accel_m_s2)
            move_l(start, push.transit_speed_m_s, push.accel_m_s2)
            frame()
            move_l(
                np.array([push.contact_x_m, push.contact_y_m, push.height_m]),
                push.speed_m_s,
                push.accel_m_s2,
            )
            frame()
            move_l(target, push.speed_m_s, push.accel_m_s2)
            move_l(retreat, push.transit_speed_m_s, push.accel_m_s2)
            frame()
            times.append(time.perf_counter() - t0)
        control.stopScript()
        control.disconnect()
        receive.disconnect()
    return CycleTiming("through ur_rtde + bus (sim process, rtf 0)", times)
