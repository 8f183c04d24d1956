"""The noise floor of push prediction: the same push from the same start repeated in the sim with its process
noise on (friction field, per-push friction, support pressure, tip jitter). The spread of the outcomes is what
no model can predict (Bauza & Rodriguez 2017). Two floors from the same repeats:
- process: the true transforms (ground truth poses): the physics' own spread;
- as recorded: P and P' localised by the camera as the explorer does (rendered frames, AprilTags, settled pose,
  the arm moved clear first), so the localisation's noise is in it, as it is in every dataset row;
- as recorded, from anywhere: each repeat from another random start in the inner zone (any yaw). The thesis's
  features do not hold the pose, so what varies with it (the table's friction field, the localisation's
  pose-dependent error) is noise to every model too: this is the floor a model on those features can reach.
The cell runs in this process on the lab_config's sim, cell, robot and camera blocks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lab_config import LabConfig
from protocols.messages import PushSpec
from protocols.push_geometry import sample_protocol_push
from protocols.se2 import SE2Pose, relative_arrays
from services.learner.evaluation import Errors, errors_between

MAX_LOCALIZE_FRAMES = 30


@dataclass(frozen=True)
class NoiseFloor:
    pushes_count: int
    repeats_count: int
    process: Errors  # of each repeat's transform against its push's mean outcome
    recorded: Errors
    recorded_any_start: Errors


def spread(transforms: list[np.ndarray], rotation_weight: float) -> Errors:
    """Mean distance of each repeat's transform (rows of x, y, yaw) to its push's mean (yaw: the circular mean),
    averaged over the pushes."""
    per_push = []
    for t in transforms:
        mean = t.mean(axis=0)
        mean[2] = float(np.angle(np.exp(1j * t[:, 2]).mean()))
        per_push.append(errors_between(t, mean, rotation_weight))
    return Errors(
        *(float(np.mean([getattr(e, f) for e in per_push])) for f in ("translation_cm", "rotation_rad", "se2_m"))
    )


def measure_noise_floor(
    lab: LabConfig, pushes: int, repeats: int, seed: int = 0, rotation_weight: float = 0.5,
    progress: Callable[[], None] = lambda: None,
) -> NoiseFloor:  # fmt: skip
    from protocols.frame_pixels import frame_pixels
    from services.camera.config import CameraServiceConfig
    from services.camera.tag_detectors import make_detector
    from services.camera.tag_localizer import TagLocalizer
    from services.explorer.config import ExplorerConfig
    from services.robot.camera_view import rest_points_after_push
    from services.robot.config import RobotConfig
    from services.robot.push_path import push_waypoints
    from services.sim.cell_errors import draw_errors
    from services.sim.config import SimConfig
    from services.sim.rendered_cell import rendered_cell
    from services.sim.scripted_push import InProcessArm

    if pushes < 1 or repeats < 2:
        raise ValueError(f"the noise floor needs at least 1 push repeated twice (got {pushes} x {repeats})")
    sim_cfg, robot_cfg, cam_cfg = lab.services["sim"], lab.services["robot"], lab.services["camera"]
    assert isinstance(sim_cfg, SimConfig) and isinstance(robot_cfg, RobotConfig)
    assert isinstance(cam_cfg, CameraServiceConfig)
    sim_cfg = sim_cfg.model_copy(update={"camera": sim_cfg.camera.model_copy(update={"frame_rate_hz": 0.0})})
    cell = lab.cell
    rng = np.random.default_rng(seed)
    start = cell.box.start_pose
    true_t, seen_t, anywhere_t = [], [], []
    with rendered_cell(cell, sim_cfg, draw_errors(sim_cfg.errors, len(cell.tags.bundle_tag_ids))) as rc:
        arm = InProcessArm.for_cell(rc.physics)
        detector = make_detector(cam_cfg.detector, cam_cfg.pupil_quad_decimate_ratio)
        localizer = TagLocalizer(cam_cfg, cell, detector, None)

        def move(point: tuple[float, float, float], speed: float) -> None:
            arm.move_l(np.array(point), speed, robot_cfg.accel_m_s2, settle_s=0.0)

        def localize() -> SE2Pose:
            localizer.restart_settling()
            for _ in range(MAX_LOCALIZE_FRAMES):
                header, data = rc.frame()
                found = localizer.process(frame_pixels(header, data), header.intrinsics)
                if found is not None and found.settled:
                    return found.filtered
            raise RuntimeError(f"no settled pose of the box within {MAX_LOCALIZE_FRAMES} frames")

        def cycle(push: PushSpec, at: SE2Pose) -> tuple[SE2Pose, SE2Pose, SE2Pose, SE2Pose]:
            """Put the box at `at`, localise it, push, move clear, localise again: (true P, seen P, true P',
            seen P'). The arm waits at the push's view-clear rest point while the camera looks."""
            wp = push_waypoints(at, push, cell, robot_cfg)
            rests = rest_points_after_push(wp.retreat, at, wp.direction_rad, push.distance_m, cell, robot_cfg)
            rest = rests[0] if rests else robot_cfg.park_point_m
            move(rest, robot_cfg.transit_speed_m_s)
            rc.reset_box(at)
            arm.run(settle_s=0.2)  # the box settles on its feet
            p_true, p_seen = rc.physics.box_pose(), localize()
            move(wp.above_start, robot_cfg.transit_speed_m_s)
            move(wp.start, robot_cfg.transit_speed_m_s)
            move(wp.target, robot_cfg.push_speed_m_s)
            move(wp.retreat, robot_cfg.transit_speed_m_s)
            move(rest, robot_cfg.transit_speed_m_s)
            arm.run(settle_s=0.2)
            return p_true, p_seen, rc.physics.box_pose(), localize()

        for _ in range(pushes):
            push = sample_protocol_push(rng, cell.box.footprint, ExplorerConfig().protocol)
            truth, seen, anywhere = [], [], []
            for k in range(2 * repeats):
                at = start if k < repeats else _random_start(rng, cell.zones.inner_radius_m)
                p_true, p_seen, p_after_true, p_after_seen = cycle(push, at)
                if k < repeats:
                    truth.append(relative_arrays(p_after_true.as_tuple(), p_true.as_tuple()))
                    seen.append(relative_arrays(p_after_seen.as_tuple(), p_seen.as_tuple()))
                else:
                    anywhere.append(relative_arrays(p_after_seen.as_tuple(), p_seen.as_tuple()))
                progress()
            true_t.append(np.array(truth))
            seen_t.append(np.array(seen))
            anywhere_t.append(np.array(anywhere))
    w = rotation_weight
    return NoiseFloor(pushes, repeats, spread(true_t, w), spread(seen_t, w), spread(anywhere_t, w))


def _random_start(rng: np.random.Generator, radius_m: float) -> SE2Pose:
    r, phi = radius_m * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
    return SE2Pose.of(float(r * np.cos(phi)), float(r * np.sin(phi)), float(rng.uniform(-np.pi, np.pi)))
