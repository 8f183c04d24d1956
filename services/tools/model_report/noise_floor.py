"""The noise floor of push prediction: the same push from the same start repeated in the sim with its process
noise on (friction field, per-push friction, support pressure, tip jitter). The spread of the outcomes is what
no model can predict (Bauza & Rodriguez 2017). Two floors from the same repeats:
- process: the true transforms (ground truth poses): the physics' own spread;
- as recorded: P and P' localised by the camera as the explorer does (rendered frames, AprilTags, settled pose,
  the arm moved clear first), so the localisation's noise is in it, as it is in every dataset row;
- as recorded, from anywhere: each repeat from another random start in the inner zone (any yaw). The thesis's
  features do not hold the pose, so what varies with it (the table's friction field, the localisation's
  pose-dependent error) is noise to every model too: this is the floor a model on those features can reach.
The cell is the in-process cell of the benches (`services/tools/in_process_cell.py`) on the lab_config's sim, cell,
robot and camera blocks: the robot's own waypoints, IK checks and rest-point rule, the camera's localiser."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lab_config import LabConfig
from protocols.messages import PushSpec
from protocols.push_geometry import sample_protocol_push
from protocols.se2 import SE2Pose, relative_arrays
from services.learner.evaluation import Errors, errors_between

#: random starts drawn for a push the robot refuses from one (outside its workspace) before giving up
MAX_START_DRAWS = 20


@dataclass(frozen=True)
class NoiseFloor:
    pushes_count: int
    repeats_count: int
    process: Errors  # of each repeat's transform against its push's mean outcome
    recorded: Errors
    recorded_any_start: Errors
    # per push: its thesis inputs, and the standard deviation of its recorded transforms (m, m, rad) over the
    # repeats from the same start and from any start (what a probabilistic model's predicted spread should match)
    push_inputs: tuple[tuple[float, ...], ...] = ()
    recorded_std: tuple[tuple[float, ...], ...] = ()
    anywhere_std: tuple[tuple[float, ...], ...] = ()


def spread(transforms: list[np.ndarray], rotation_weight: float) -> Errors:
    """The mean distance of a repeat's transform (rows of x, y, yaw) to its push's true mean outcome, averaged over
    the pushes: what a model that predicts that mean scores. Measured against the repeats' own mean (yaw: the
    circular mean) and scaled by sqrt(n / (n - 1)): a repeat's offset from the mean of n repeats has (n - 1) / n
    of its offset's variance from the true mean, and a distance scales with the offset (Gaussian noise), so the
    plain figure reads 5 % low at 10 repeats."""
    per_push = []
    for t in transforms:
        mean = t.mean(axis=0)
        mean[2] = float(np.angle(np.exp(1j * t[:, 2]).mean()))
        unbiased = float(np.sqrt(len(t) / (len(t) - 1)))
        e = errors_between(t, mean, rotation_weight)
        per_push.append(Errors(e.translation_cm * unbiased, e.rotation_rad * unbiased, e.se2_m * unbiased))
    return Errors(
        *(float(np.mean([getattr(e, f) for e in per_push])) for f in ("translation_cm", "rotation_rad", "se2_m"))
    )


def stds(transforms: list[np.ndarray]) -> tuple[tuple[float, ...], ...]:
    """Each push's standard deviation of x, y and (circular, wrapped) yaw over its repeats."""
    out = []
    for t in transforms:
        yaw_mean = float(np.angle(np.exp(1j * t[:, 2]).mean()))
        dyaw = np.angle(np.exp(1j * (t[:, 2] - yaw_mean)))
        out.append(
            (float(t[:, 0].std(ddof=1)), float(t[:, 1].std(ddof=1)), float(np.sqrt((dyaw**2).sum() / (len(t) - 1))))
        )
    return tuple(out)


def measure_noise_floor(
    lab: LabConfig, pushes: int, repeats: int, seed: int = 0, rotation_weight: float = 0.5,
    progress: Callable[[], None] = lambda: None,
) -> NoiseFloor:  # fmt: skip
    from services.explorer.config import ExplorerConfig
    from services.tools.in_process_cell import PushRefused, in_process_cell

    if pushes < 1 or repeats < 2:
        raise ValueError(f"the noise floor needs at least 1 push repeated twice (got {pushes} x {repeats})")
    rng = np.random.default_rng(seed)
    start = lab.cell.box.start_pose
    true_t, seen_t, anywhere_t, inputs = [], [], [], []
    with in_process_cell(lab, watch_collisions=False) as c:

        def cycle(push: PushSpec, at: SE2Pose) -> tuple[SE2Pose, SE2Pose, SE2Pose, SE2Pose]:
            """The arm parked out of view, the box put at `at`, localised, pushed as the robot pushes (its
            waypoints, IK checks and view-clear rest point), localised again: (true P, seen P, true P', seen P')."""
            c.park()
            c.reset_box(at)
            c.settle()
            p_true, p_seen = c.true_pose(), c.localize()[0].pose
            c.push(at, push)
            c.settle()
            return p_true, p_seen, c.true_pose(), c.localize()[0].pose

        for _ in range(pushes):
            push = sample_protocol_push(rng, lab.cell.box.footprint, ExplorerConfig().protocol)
            inputs.append((push.approach_x_m, push.approach_y_m, push.approach_normal_rad, push.push_angle_rad,
                           push.distance_m))  # fmt: skip
            truth, seen, anywhere = [], [], []
            for k in range(2 * repeats):
                for _attempt in range(MAX_START_DRAWS):
                    at = start if k < repeats else _random_start(rng, lab.cell.zones.inner_radius_m)
                    try:
                        p_true, p_seen, p_after_true, p_after_seen = cycle(push, at)
                        break
                    except PushRefused:
                        if k < repeats:
                            raise  # the push from the cell's start is one the robot makes
                else:
                    raise RuntimeError(f"the robot refused this push from {MAX_START_DRAWS} random starts: {push}")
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
    return NoiseFloor(pushes, repeats, spread(true_t, w), spread(seen_t, w), spread(anywhere_t, w), tuple(inputs),
                      stds(seen_t), stds(anywhere_t))  # fmt: skip


def _random_start(rng: np.random.Generator, radius_m: float) -> SE2Pose:
    r, phi = radius_m * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
    return SE2Pose.of(float(r * np.cos(phi)), float(r * np.sin(phi)), float(rng.uniform(-np.pi, np.pi)))
