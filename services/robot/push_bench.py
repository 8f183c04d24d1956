"""Push execution through ur_rtde against the sim: where the pusher first touches the box vs the commanded
approach point (box frame, the sim's pusher offset switched off: the error before injected pusher error), and
whether any other arm part ever comes near the box. Sim and robot run as processes; poses are ground truth."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from protocols import topics
from protocols.bus import Bus
from protocols.messages import ContactReport, ObjectPose, PushRequest, ResetObjectRequest, SE2Pose
from protocols.push_geometry import sample_push
from services.runtime.bounded_wait import wait_until
from services.runtime.service_processes import service_processes, sim_sections, throwaway_lab

ADDRESS = "127.0.0.10"


@dataclass
class PushBenchResult:
    pushes: int = 0  # asked for: the denominator of every figure
    approach_errors_m: list[float] = field(default_factory=list)  # pushes answered ok and in contact
    arm_box_contacts: int = 0
    failed: list[str] = field(default_factory=list)  # refused or failed pushes, and ok ones with no contact seen
    seconds_per_push: list[float] = field(default_factory=list)

    @property
    def good_ratio(self) -> float:
        """Pushes answered ok whose first contact was seen, of all pushes asked for."""
        return len(self.approach_errors_m) / self.pushes if self.pushes else 0.0


def run_push_bench(pushes: int, progress: Callable[[str], None] = print) -> PushBenchResult:
    result = PushBenchResult(pushes=pushes)
    blocks = sim_sections(ADDRESS, 4.0, "[services.sim.errors]\npusher_offset_std_m = 0.0") + (
        f'[services.robot]\narm_host = "{ADDRESS}"\n'
    )
    with throwaway_lab("pushbench", blocks) as (lab, bus, cfg):
        truths: list[ObjectPose] = []
        contacts: list[ContactReport] = []
        bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
        bus.subscribe(topics.CONTACT_REPORT, lambda m, k: contacts.append(m))
        with service_processes(cfg, bus, "sim", "robot"):
            rng = np.random.default_rng(3)
            for i in range(pushes):
                if i % 5 == 0:
                    _reset_somewhere(bus, rng, truths)
                pose = truths[-1].pose
                spec = sample_push(rng, lab.cell.box.footprint, 0.02)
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
                if first is None:
                    result.failed.append(f"push {i}: answered ok, but the pusher never touched the box")
                else:
                    result.approach_errors_m.append(
                        math.hypot(first.point_box_m[0] - spec.approach_x_m, first.point_box_m[1] - spec.approach_y_m)
                    )
                if (i + 1) % 5 == 0:
                    progress(f"{i + 1}/{pushes} pushes")
            result.arm_box_contacts = len([c for c in contacts if c.kind == "arm_box"])
    return result


def _reset_somewhere(bus: Bus, rng: np.random.Generator, truths: list[ObjectPose]) -> None:
    """Put the box at a random pose and wait for ground truth taken after it (bounded)."""
    reply = bus.query(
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
    with contextlib.suppress(TimeoutError):  # judged below on the truth there is
        wait_until(lambda: truths and truths[-1].stamp_ns > reply.stamp_ns, 5.0, "a true pose after the push",
                   period_s=0.02)  # fmt: skip
