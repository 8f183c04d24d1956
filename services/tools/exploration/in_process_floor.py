"""The floor of `pushlab bench explore`: the exploration cycle of thesis 4.1.2 stepped, rendered and detected in
one process, without the bus, RTDE or other processes: the same push choice and zones
(`services/explorer/push_choice.py`), the robot's waypoints and view-clear rest point, the sim's physics,
controller and renderer, the camera's tag localiser with its settle rule, and the same dataset writer. What the
full pipeline costs beyond this is the price of the lab's processes."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lab_config import LabConfig
from protocols import push_dataset
from protocols.messages import PushSample, now_ns
from services.explorer.config import ExplorerConfig
from services.explorer.push_choice import coverage_of, next_push
from services.sim.config import SimConfig


@dataclass
class FloorResult:
    seconds_per_sample: list[float] = field(default_factory=list)
    interventions: int = 0
    refused: int = 0

    @property
    def pushes_per_hour(self) -> float:
        return 3600.0 / float(np.median(self.seconds_per_sample)) if self.seconds_per_sample else 0.0


def run_floor(
    lab: LabConfig, dataset: Path, samples: int, progress: Callable[[int], None] = lambda n: None
) -> FloorResult:
    from services.tools.in_process_cell import PushRefused, in_process_cell

    cell = lab.cell
    sim_cfg = lab.services["sim"]
    assert isinstance(sim_cfg, SimConfig)
    explorer = ExplorerConfig(dataset_dir=str(dataset), robot_id="floor")
    push_dataset.write_card(
        dataset,
        push_dataset.DatasetCard(
            name=dataset.name, protocol=explorer.protocol, object_variant=cell.box.variant, created_ns=now_ns()
        ),
    )
    result = FloorResult()
    with (
        in_process_cell(lab, watch_collisions=False) as rc,  # the lab's sim checks the arm once a period only
        push_dataset.DatasetWriter(dataset, "floor", explorer.part_size_count) as writer,
    ):
        suffix = {"jpeg": "jpg", "png": "png"}.get(sim_cfg.camera.encoding, "raw")
        pose, _ = rc.localize()
        n = 0
        rng = np.random.default_rng(explorer.seed)
        coverage = coverage_of(explorer, cell)
        t0 = time.perf_counter()
        while n < samples:
            zoned = next_push(rng, explorer, cell, pose.pose, coverage)
            if zoned is None:
                rc.reset_box(cell.box.start_pose)
                result.interventions += 1
                pose, _ = rc.localize()
                continue
            try:
                frames = rc.push(pose.pose, zoned.push, frames=True)
            except PushRefused:
                result.refused += 1
                continue
            after, after_data = rc.localize()
            sample_id = f"floor-{n:06d}"
            files = tuple(
                writer.write_snapshot(sample_id, moment, data, suffix)
                for moment, data in (("before", frames.before), ("contact", frames.contact), ("after", after_data))
            )
            writer.add(
                PushSample(
                    sample_id=sample_id, dataset=dataset.name, robot="floor", protocol=explorer.protocol,
                    object_variant=cell.box.variant, zone=zoned.zone, push=zoned.push, start_pose=pose.pose,
                    result_pose=after.pose, snapshot_files=files,
                )
            )  # fmt: skip
            coverage.add(pose.pose)
            pose = after
            n += 1
            t1 = time.perf_counter()
            result.seconds_per_sample.append(t1 - t0)
            t0 = t1
            progress(n)
    return result
