"""Push execution through ur_rtde against the sim: where the pusher first touches the box vs the commanded
approach point (box frame, the sim's pusher offset switched off: the error before injected pusher error), and
whether any other arm part ever comes near the box. Sim and robot run as processes; poses are ground truth."""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lab_config import load_lab_config
from protocols import topics
from protocols.bus import Bus, BusEndpoints
from protocols.messages import ContactReport, ObjectPose, PushRequest, ResetObjectRequest, SE2Pose
from services.bench.bus_bench import free_port
from services.robot.push_path import random_push

ADDRESS = "127.0.0.10"


@dataclass
class PushBenchResult:
    approach_errors_m: list[float] = field(default_factory=list)
    arm_box_contacts: int = 0
    failed: list[str] = field(default_factory=list)
    seconds_per_push: list[float] = field(default_factory=list)


def _start(module: str, cfg: Path, bus: Bus, name: str) -> subprocess.Popen:
    ready = threading.Event()
    bus.subscribe(topics.HEARTBEAT, lambda m, k: ready.set() if m.state == "ok" else None, service=name)
    proc = subprocess.Popen(
        [sys.executable, "-m", module, "--config", str(cfg)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    if not ready.wait(60):
        proc.kill()
        raise RuntimeError(f"{name} did not start")
    return proc


def run_push_bench(pushes: int, progress: Callable[[str], None] = print) -> PushBenchResult:
    result = PushBenchResult()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "bench.toml"
        cfg.write_text(f"""
[lab]
lab_id = "pushbench"
runs_dir = "{tmp}/runs"
[bus]
hub_endpoint = "tcp/127.0.0.1:{free_port()}"
[services.sim]
real_time_factor_ratio = 4.0
[services.sim.rtde]
host = "{ADDRESS}"
[services.sim.camera]
frame_rate_hz = 0.0
[services.sim.errors]
pusher_offset_std_m = 0.0
[services.robot]
arm_host = "{ADDRESS}"
""")
        lab = load_lab_config(cfg)
        with Bus(lab.lab.lab_id, "bench", BusEndpoints(listen=(lab.bus.hub_endpoint,))) as bus:
            truths: list[ObjectPose] = []
            contacts: list[ContactReport] = []
            bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
            bus.subscribe(topics.CONTACT_REPORT, lambda m, k: contacts.append(m))
            procs = [_start("services.sim", cfg, bus, "sim")]
            try:
                procs.append(_start("services.robot", cfg, bus, "robot"))
                rng = np.random.default_rng(3)
                for i in range(pushes):
                    if i % 5 == 0:
                        bus.query(
                            topics.RESET_OBJECT,
                            ResetObjectRequest(
                                pose=SE2Pose(
                                    x_m=float(rng.uniform(-0.1, 0.1)),
                                    y_m=float(rng.uniform(-0.1, 0.05)),
                                    yaw_rad=float(rng.uniform(-math.pi, math.pi)),
                                )
                            ),
                            timeout_s=10,
                        )
                        time.sleep(0.3)
                    pose = truths[-1].pose
                    spec = random_push(rng, 0.23, 0.162, 0.02)
                    x, y = spec.approach_x_m, spec.approach_y_m
                    before = len(contacts)
                    t0 = time.perf_counter()
                    reply = bus.query(
                        topics.EXECUTE_PUSH,
                        PushRequest(request_id=f"bench-{i}", object_pose=pose, push=spec),
                        timeout_s=120,
                    )
                    result.seconds_per_push.append(time.perf_counter() - t0)
                    if not reply.ok:
                        result.failed.append(reply.reason)
                        continue
                    first = next((c for c in contacts[before:] if c.kind == "pusher_box"), None)
                    if first is not None:
                        result.approach_errors_m.append(math.hypot(first.point_box_m[0] - x, first.point_box_m[1] - y))
                    if (i + 1) % 5 == 0:
                        progress(f"{i + 1}/{pushes} pushes")
                result.arm_box_contacts = len([c for c in contacts if c.kind == "arm_box"])
            finally:
                for p in reversed(procs):
                    p.terminate()
                    p.wait(20)
    return result
