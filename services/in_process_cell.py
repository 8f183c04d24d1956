"""The simulated cell, the robot's pushes and the camera's localiser in one process, without the bus, RTDE or
other processes: the sim's physics (with its process noise), controller and renderer, the robot's waypoints
(thesis 4.1.1) and view-clear rest point, and the camera's tag localiser with its settle rule. Benchmarks use it
to measure what the lab's pipeline adds (`pushlab bench explore`'s floor) or to run many executions against the
same physics and pixels the lab has (`pushlab bench plan`)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

import numpy as np

from lab_config import LabConfig
from lab_config.cell import CellConfig
from protocols.messages import ObjectPose, PushSpec, SE2Pose
from services.camera.config import CameraServiceConfig
from services.robot.camera_view import rest_points_after_push
from services.robot.config import RobotConfig
from services.robot.push_path import push_waypoints, workspace_problems
from services.sim.config import SimConfig

MAX_LOCALIZE_FRAMES = 30
#: rest points tried after a push before the park point (as the robot service does)
MAX_REST_CANDIDATES = 8


class PushRefused(ValueError):
    """The robot would refuse this push (outside its workspace), as the robot service does."""


@dataclass
class PushFrames:
    """Frames rendered at Start and at contact (the explorer's snapshots 1 and 2)."""

    before: bytes = b""
    contact: bytes = b""


@dataclass
class InProcessCell:
    lab: LabConfig
    cell: CellConfig
    sim_cfg: SimConfig
    robot_cfg: RobotConfig
    stack: ExitStack
    box_obstacle_contacts: int = 0  # control periods in which the box touched an obstacle
    pushes_count: int = 0
    _touching: bool = field(default=False, repr=False)

    def _open(self) -> None:
        from services.camera.tag_detectors import make_detector
        from services.camera.tag_localizer import TagLocalizer
        from services.sim.cell_errors import draw_errors
        from services.sim.rendered_cell import rendered_cell
        from services.sim.scripted_push import InProcessArm

        cam_cfg = self.lab.services["camera"]
        assert isinstance(cam_cfg, CameraServiceConfig)
        errors = draw_errors(self.sim_cfg.errors, len(self.cell.tags.bundle_tag_ids))
        self.rendered = self.stack.enter_context(rendered_cell(self.cell, self.sim_cfg, errors))
        self.arm = InProcessArm.for_cell(self.rendered.physics)
        self.localizer = TagLocalizer(
            cam_cfg, self.cell, make_detector(cam_cfg.detector, cam_cfg.pupil_quad_decimate_ratio), None
        )
        if self.cell.obstacles:
            self.arm.watch = self._watch_obstacles

    def _watch_obstacles(self) -> None:
        touching = self.rendered.physics.box_obstacle_contact()
        if touching and not self._touching:
            self.box_obstacle_contacts += 1
        self._touching = touching

    def move(self, point: tuple[float, float, float], speed_m_s: float) -> None:
        self.arm.move_l(np.array(point), speed_m_s, self.robot_cfg.accel_m_s2, settle_s=0.0)

    def localize(self) -> tuple[ObjectPose, bytes]:
        """A settled pose from fresh frames (the camera service's rule), with the frame it settled on."""
        from services.camera.frame_sources import decode_frame

        self.localizer.restart_settling()
        for _ in range(MAX_LOCALIZE_FRAMES):
            header, data = self.rendered.frame()
            found = self.localizer.process(decode_frame(header, data), header.intrinsics)
            if found is not None and found.settled:
                pose = ObjectPose(stamp_ns=header.stamp_ns, pose=found.filtered, quality=found.quality, settled=True)
                return pose, data
        raise RuntimeError(f"no settled pose within {MAX_LOCALIZE_FRAMES} frames")

    def push(self, object_pose: SE2Pose, push: PushSpec, frames: bool = False) -> PushFrames:
        """One push as the robot makes it (above Start, down, through, up, to a view-clear rest point); the box
        is where `object_pose` says it is only as far as the localisation is right."""
        wp = push_waypoints(object_pose, push, self.cell, self.robot_cfg)
        problems = workspace_problems(wp, self.cell, self.robot_cfg)
        if problems:
            raise PushRefused("; ".join(problems))
        cfg = self.robot_cfg
        unreachable = [name for name in ("start", "target", "retreat") if not self._reachable(getattr(wp, name))]
        if unreachable:  # the robot service asks its controller the same before it pushes
            raise PushRefused(f"no inverse kinematics for {', '.join(unreachable)}")
        out = PushFrames()
        # the arm rests at retreat height (above transit height) after every push: no lift, as in the robot
        self.move(wp.above_start, cfg.transit_speed_m_s)
        self.move(wp.start, cfg.transit_speed_m_s)
        if frames:
            out.before = self.rendered.frame()[1]
        self.move(wp.contact, cfg.push_speed_m_s)
        if frames:
            out.contact = self.rendered.frame()[1]
        self.move(wp.target, cfg.push_speed_m_s)
        self.move(wp.retreat, cfg.transit_speed_m_s)
        rests = rest_points_after_push(wp.retreat, object_pose, wp.direction_rad, push.distance_m, self.cell, cfg)
        rest = next((r for r in [*rests[:MAX_REST_CANDIDATES], cfg.park_point_m] if self._reachable(r)), wp.retreat)
        if rest != wp.retreat:
            self.move(rest, cfg.transit_speed_m_s)
        self.pushes_count += 1
        return out

    def park(self) -> None:
        """The arm to its park point (beside the base, out of the camera's view); after a push it rests at
        retreat height, above everything on the table."""
        self.move(self.robot_cfg.park_point_m, self.robot_cfg.transit_speed_m_s)

    def _reachable(self, point: tuple[float, float, float]) -> bool:
        from protocols.se2 import tool_down_pose_in_base
        from services.sim import ur_kinematics as kin

        r = self.cell.robot
        target = kin.pose_to_matrix(np.array(tool_down_pose_in_base(point, r.base_pose, r.base_height_m)))
        return bool(kin.inverse_all(self.arm.arm.dh, target, self.arm.arm.tcp))

    def reset_box(self, pose: SE2Pose) -> SE2Pose:
        self._touching = False
        return self.rendered.reset_box(pose)

    def true_pose(self) -> SE2Pose:
        """Evaluation only: where the box really is."""
        return self.rendered.physics.box_pose()


@contextmanager
def in_process_cell(
    lab: LabConfig, cell: CellConfig | None = None, frame_rate_hz: float = 0.0
) -> Iterator[InProcessCell]:
    """The cell (the lab's, or another, e.g. with a scenario's obstacles) with no periodic frames: frames come
    when asked for."""
    sim_cfg = lab.services["sim"]
    robot_cfg = lab.services["robot"]
    assert isinstance(sim_cfg, SimConfig) and isinstance(robot_cfg, RobotConfig)
    sim_cfg = sim_cfg.model_copy(update={"camera": sim_cfg.camera.model_copy(update={"frame_rate_hz": frame_rate_hz})})
    with ExitStack() as stack:
        c = InProcessCell(lab, cell or lab.cell, sim_cfg, robot_cfg, stack)
        c._open()
        yield c
