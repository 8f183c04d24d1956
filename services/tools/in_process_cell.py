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
from services.robot.camera_view import rest_choices
from services.robot.config import RobotConfig
from services.robot.push_executor import PushRefused  # the robot's refusal: the same error as the service's
from services.robot.push_path import PushWaypoints, base_to_table, push_waypoints, workspace_problems
from services.sim.config import SimConfig

#: frames the localiser gets to report a settled pose before a localisation fails
MAX_LOCALIZE_FRAMES = 30


class ProtectiveStop(RuntimeError):
    """The arm or the pusher touched the world during a push: the controller stopped it where it was, as the
    sim's controller (and a UR's safety system) does."""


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
    #: evaluation: every collision of any part, at every physics step (benches that judge by them); off, the arm is
    #: checked once per control period for touching the world, as the sim's controller does (a floor to compare
    #: the lab against must not pay for an evaluation the lab does not make)
    watch_collisions: bool = True
    pushes_count: int = 0
    _stopped: tuple[str, ...] = field(default=(), repr=False)  # the arm-world contacts that stopped the arm

    def _open(self) -> None:
        from services.camera.tag_detectors import make_detector
        from services.camera.tag_localizer import TagLocalizer
        from services.sim.cell_errors import draw_errors
        from services.sim.rendered_cell import rendered_cell
        from services.sim.scripted_push import InProcessArm

        cam_cfg = self.lab.services["camera"]
        assert isinstance(cam_cfg, CameraServiceConfig)
        from services.sim.collision_watch import CollisionWatch

        errors = draw_errors(self.sim_cfg.errors, len(self.cell.tags.bundle_tag_ids))
        self.rendered = self.stack.enter_context(rendered_cell(self.cell, self.sim_cfg, errors))
        self.arm = InProcessArm.for_cell(self.rendered.physics)
        self._detector = make_detector(cam_cfg.detector, cam_cfg.pupil_quad_decimate_ratio)
        self._new_localizer = lambda: TagLocalizer(cam_cfg, self.cell, self._detector, None)
        self.localizer = self._new_localizer()
        self.collisions = CollisionWatch(self.rendered.physics)
        self._steps_seen = 0
        self._watch_arm()

    def _watch_arm(self) -> None:
        """The arm's step watch: every collision at every physics step when evaluating, else the controller's
        once-per-tick check that the arm touches nothing."""
        self.arm.step_watch = self._watch_collisions if self.watch_collisions else self._watch_arm_each_tick

    def _watch_arm_each_tick(self) -> None:
        """Once per control period (the arm's steps per tick): the arm touching the world stops it."""
        self._steps_seen += 1
        if self._steps_seen % self.arm.steps_per_tick or self._stopped:
            return
        hits = self.rendered.physics.contacts.arm_collisions()
        if hits:
            self._stopped = tuple(sorted(set(hits)))
            self.arm.arm.halt(self.rendered.physics.arm_q())

    def _watch_collisions(self) -> None:
        """Every physics step: count collisions; an arm part or the pusher touching the world stops the arm."""
        from services.sim.collision_watch import ARM_WORLD_KINDS

        started = self.collisions.step()
        hits = tuple(k for k in started if k in ARM_WORLD_KINDS)
        if hits and not self._stopped:
            self._stopped = hits
            self.arm.arm.halt(self.rendered.physics.arm_q())

    def start_run(self, pose: SE2Pose, seed: int) -> SE2Pose:
        """A benchmark run's fresh start: the arm at home, the box at `pose`, the process noise and the camera's
        sensor noise drawn from `seed`, a fresh localiser (the camera pose learnt anew), collisions at zero. A
        run's numbers then depend on its seed alone, not on the runs before it in this process."""
        from services.sim.collision_watch import CollisionWatch
        from services.sim.scripted_push import InProcessArm

        physics = self.rendered.physics
        physics.restart(pose, seed)
        self.arm = InProcessArm.for_cell(physics)
        self._watch_arm()
        self.rendered.renderer.reseed_sensor(seed)
        self.localizer = self._new_localizer()
        self.collisions = CollisionWatch(physics)
        self._stopped = ()
        return physics.box_pose()

    def move(self, point: tuple[float, float, float], speed_m_s: float) -> None:
        """A linear move; raises ProtectiveStop when the arm touched the world on the way (it stops there)."""
        self.arm.move_l(np.array(point), speed_m_s, self.robot_cfg.accel_m_s2, settle_s=0.0)
        if self._stopped:
            raise ProtectiveStop(f"protective stop: {', '.join(self._stopped)}")

    def _make_safe(self) -> None:
        """After a protective stop, as the robot service does: release it and lift straight up to retreat height
        (contacts on the way up are counted, they stop nothing)."""
        self._stopped = ("released",)  # the lift itself is not stopped again
        x, y, _ = base_to_table(list(self.arm.arm.tcp_pose()), self.cell)
        self.arm.move_l(np.array((x, y, self.robot_cfg.retreat_height_m)), self.robot_cfg.transit_speed_m_s,
                        self.robot_cfg.accel_m_s2, settle_s=0.0)  # fmt: skip
        self._stopped = ()

    def localize(self) -> tuple[ObjectPose, bytes]:
        """A settled pose from fresh frames (the camera service's rule), with the frame it settled on."""
        from protocols.frame_pixels import frame_pixels

        self.localizer.restart_settling()
        for _ in range(MAX_LOCALIZE_FRAMES):
            header, data = self.rendered.frame()
            found = self.localizer.process(frame_pixels(header, data), header.intrinsics)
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
        unreachable = [name for name in ("start", "target", "retreat") if not self._reachable(getattr(wp, name))]
        if unreachable:  # the robot service asks its controller the same before it pushes
            raise PushRefused(f"no inverse kinematics for {', '.join(unreachable)}")
        try:
            return self._push_moves(object_pose, push, wp, frames)
        except ProtectiveStop:
            self._make_safe()
            raise

    def _push_moves(self, object_pose: SE2Pose, push: PushSpec, wp: PushWaypoints, frames: bool) -> PushFrames:
        cfg = self.robot_cfg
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
        choices = rest_choices(wp.retreat, object_pose, wp.direction_rad, push.distance_m, self.cell, cfg)
        rest = next((r for r in choices if self._reachable(r)), None)  # the robot service's rule
        if rest is not None:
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

    def settle(self, seconds: float = 0.2) -> None:
        """Physics steps with the arm holding still (the box comes to rest on its feet)."""
        self.arm.run(settle_s=seconds)

    def reset_box(self, pose: SE2Pose) -> SE2Pose:
        placed = self.rendered.reset_box(pose)
        self.collisions.reset()
        return placed

    def true_pose(self) -> SE2Pose:
        """Evaluation only: where the box really is."""
        return self.rendered.physics.box_pose()


@contextmanager
def in_process_cell(
    lab: LabConfig, cell: CellConfig | None = None, frame_rate_hz: float = 0.0, watch_collisions: bool = True
) -> Iterator[InProcessCell]:
    """The cell (the lab's, or another, e.g. with a scenario's obstacles) with no periodic frames: frames come
    when asked for. `watch_collisions`: see InProcessCell."""
    sim_cfg = lab.services["sim"]
    robot_cfg = lab.services["robot"]
    assert isinstance(sim_cfg, SimConfig) and isinstance(robot_cfg, RobotConfig)
    sim_cfg = sim_cfg.model_copy(update={"camera": sim_cfg.camera.model_copy(update={"frame_rate_hz": frame_rate_hz})})
    with ExitStack() as stack:
        c = InProcessCell(lab, cell or lab.cell, sim_cfg, robot_cfg, stack, watch_collisions)
        c._open()
        yield c
