"""The floor of `pushlab bench explore`: the exploration cycle of thesis 4.1.2 stepped, rendered and detected in
one process, without the bus, RTDE or other processes: the same sampler and zones, the robot's waypoints and
view-clear rest point, the sim's physics, controller and renderer, the camera's tag localiser with its settle
rule, and the same dataset writer. What the full pipeline costs beyond this is the price of the lab's processes."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lab_config import LabConfig
from protocols import push_dataset
from protocols.messages import ObjectPose, PushSample, now_ns
from services.camera.config import CameraServiceConfig
from services.explorer.config import ExplorerConfig
from services.explorer.push_sampler import draw_push
from services.robot.camera_view import rest_points_after_push
from services.robot.config import RobotConfig
from services.robot.push_path import push_waypoints, workspace_problems
from services.sim.config import SimConfig

MAX_LOCALIZE_FRAMES = 30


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
    from services.camera.frame_sources import decode_frame
    from services.camera.tag_detectors import make_detector
    from services.camera.tag_localizer import TagLocalizer
    from services.sim.cell_errors import draw_errors
    from services.sim.rendered_cell import rendered_cell
    from services.sim.scripted_push import InProcessArm

    cell = lab.cell
    sim_cfg = lab.services["sim"]
    robot_cfg = lab.services["robot"]
    cam_cfg = lab.services["camera"]
    assert isinstance(sim_cfg, SimConfig) and isinstance(robot_cfg, RobotConfig)
    assert isinstance(cam_cfg, CameraServiceConfig)
    explorer = ExplorerConfig(dataset_dir=str(dataset), robot_id="floor")
    push_dataset.write_card(
        dataset,
        push_dataset.DatasetCard(
            name=dataset.name, protocol=explorer.protocol, object_variant=cell.box.variant, created_ns=now_ns()
        ),
    )
    result = FloorResult()
    sim_cfg = sim_cfg.model_copy(update={"camera": sim_cfg.camera.model_copy(update={"frame_rate_hz": 0.0})})
    with (
        rendered_cell(cell, sim_cfg, draw_errors(sim_cfg.errors, len(cell.tags.bundle_tag_ids))) as rc,
        push_dataset.DatasetWriter(dataset, "floor", explorer.part_size_count) as writer,
    ):
        arm = InProcessArm.for_cell(rc.physics)
        localizer = TagLocalizer(
            cam_cfg, cell, make_detector(cam_cfg.detector, cam_cfg.pupil_quad_decimate_ratio), None
        )

        def move(point: tuple[float, float, float], speed: float) -> None:
            arm.move_l(np.array(point), speed, robot_cfg.accel_m_s2, settle_s=0.0)

        def localize() -> tuple[ObjectPose, bytes]:
            localizer.restart_settling()
            for _ in range(MAX_LOCALIZE_FRAMES):
                header, data = rc.frame()
                found = localizer.process(decode_frame(header, data), header.intrinsics)
                if found is not None and found.settled:
                    return ObjectPose(
                        stamp_ns=header.stamp_ns, pose=found.filtered, quality=found.quality, settled=True
                    ), data
            raise RuntimeError(f"no settled pose within {MAX_LOCALIZE_FRAMES} frames")

        suffix = {"jpeg": "jpg", "png": "png"}.get(sim_cfg.camera.encoding, "raw")
        pose, _ = localize()
        n = 0
        rng = np.random.default_rng(explorer.seed)
        t0 = time.perf_counter()
        while n < samples:
            zoned = draw_push(
                rng, cell.box.footprint, explorer.protocol, cell.zones, pose.pose, explorer.max_rejections_count
            )
            if zoned is None:
                rc.reset_box(cell.box.start_pose)
                result.interventions += 1
                pose, _ = localize()
                continue
            wp = push_waypoints(pose.pose, zoned.push, cell, robot_cfg)
            if workspace_problems(wp, cell, robot_cfg):
                result.refused += 1
                continue
            # the arm rests at retreat height (above transit height) after every push: no lift, as in the robot
            move(wp.above_start, robot_cfg.transit_speed_m_s)
            move(wp.start, robot_cfg.transit_speed_m_s)
            before = rc.frame()[1]
            move(wp.contact, robot_cfg.push_speed_m_s)
            contact = rc.frame()[1]
            move(wp.target, robot_cfg.push_speed_m_s)
            move(wp.retreat, robot_cfg.transit_speed_m_s)
            rests = rest_points_after_push(
                wp.retreat, pose.pose, wp.direction_rad, zoned.push.distance_m, cell, robot_cfg
            )
            rest = rests[0] if rests else robot_cfg.park_point_m
            if rest != wp.retreat:
                move(rest, robot_cfg.transit_speed_m_s)
            after, after_data = localize()
            sample_id = f"floor-{n:06d}"
            files = tuple(
                writer.write_snapshot(sample_id, moment, data, suffix)
                for moment, data in (("before", before), ("contact", contact), ("after", after_data))
            )
            writer.add(
                PushSample(
                    sample_id=sample_id, dataset=dataset.name, robot="floor", protocol=explorer.protocol,
                    object_variant=cell.box.variant, zone=zoned.zone, push=zoned.push, start_pose=pose.pose,
                    result_pose=after.pose, snapshot_files=files,
                )
            )  # fmt: skip
            pose = after
            n += 1
            t1 = time.perf_counter()
            result.seconds_per_sample.append(t1 - t0)
            t0 = t1
            progress(n)
    return result
