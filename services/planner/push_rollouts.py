"""Predicting where pushes take the box, many at once, and the choices the sampling strategies make from those
predictions (thesis 3.4.3): the directed choice of algorithm 3.1 (and 3.2, whose candidates are chained), the
steering of algorithm 3.3. One batched model call per sampling call; single pushes go through the predictor's
cache. A model that takes the box's pose is asked at every step from where the box has got to. Pure: a predictor
and a planning cell in, arrays out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocols.model_artifact import pose_inputs
from protocols.push_predictor import PushPredictor
from protocols.se2 import compose_arrays
from services.planner.planning_cell import PlanningCell, se2_distances
from services.planner.push_controls import ControlMap

Vec = NDArray[np.float64]


@dataclass
class PushModel:
    """A push model in control space: what each control does to the box (in its frame), counted. A model that
    takes the box's pose as input (`takes_pose`) is asked with the table-frame pose each push starts from, so a
    control repeated along a path is predicted again at every step."""

    predictor: PushPredictor
    controls: ControlMap
    predictions_count: int = 0
    batches_count: int = 0

    @property
    def takes_pose(self) -> bool:
        return self.predictor.takes_pose

    def inputs(self, controls: Vec, starts: Vec | None = None) -> Vec:
        """(n, 3) controls (and, for a pose model, the (n, 3) or (3,) start poses) -> the model's input rows."""
        pushes = self.controls.pushes(controls)
        if not self.takes_pose:
            return pushes
        if starts is None:
            raise ValueError(f"model {self.predictor.model_id} takes the box's pose: give each push's start pose")
        poses = np.broadcast_to(np.asarray(starts, dtype=float), (len(pushes), 3))
        return np.hstack([pushes, pose_inputs(poses)])

    def transforms(self, controls: Vec, starts: Vec | None = None) -> Vec:
        """(n, 3) controls -> (n, 3) object-frame transforms, one batched model call."""
        inputs = self.inputs(controls, starts)
        self.predictions_count += len(inputs)
        self.batches_count += 1
        return self.predictor.predict(inputs)

    def transform_one(
        self, control: tuple[float, float, float], start: Vec | None = None
    ) -> tuple[float, float, float]:
        """One control's transform, cached: the random strategy's propagator asks again for every push it repeats
        (a pose model's rows differ with the pose, so they seldom repeat)."""
        row = self.inputs(np.asarray(control, dtype=float), start)[0]
        self.predictions_count += 1
        return self.predictor.predict_one(tuple(float(v) for v in row))

    def path(self, start: Vec, controls: Vec) -> Vec:
        """The poses a sequence of controls takes the box through from `start`: (len(controls) + 1, 3)."""
        poses = [np.asarray(start, dtype=float)]
        if not len(controls):
            return np.array(poses)
        if self.takes_pose:
            for c in controls:
                poses.append(compose_arrays(poses[-1], self.transforms(np.asarray(c)[None], poses[-1])[0]))
        else:
            for t in self.transforms(controls):
                poses.append(compose_arrays(poses[-1], t))
        return np.array(poses)


@dataclass(frozen=True)
class Rollouts:
    """k candidate controls, each repeated up to `steps` times from one start: poses (k, steps + 1, 3) and how
    many of the pushes stay valid (box on the table, clear of obstacles, the push itself executable)."""

    controls: Vec
    poses: Vec
    valid_steps: NDArray[np.int64]


def roll_out(model: PushModel, cell: PlanningCell, start: Vec, controls: Vec, steps: int) -> Rollouts:
    """Each control repeated up to `steps` times from `start`: one model call for a thesis-input model (the
    same transform at every step), one per step for a pose model (from where each candidate has got to)."""
    transforms = None if model.takes_pose else model.transforms(controls)
    inputs = model.controls.pushes(controls)
    k = len(controls)
    poses = np.empty((k, steps + 1, 3))
    poses[:, 0] = start
    alive = np.ones(k, dtype=bool)
    valid = np.zeros(k, dtype=np.int64)
    for i in range(steps):
        step = transforms if transforms is not None else model.transforms(controls, poses[:, i])
        nxt = compose_arrays(poses[:, i], step)
        poses[:, i + 1] = nxt
        alive &= cell.clear_pushes(poses[:, i], inputs) & cell.valid_poses(nxt)
        valid += alive
        if not alive.any():
            poses[:, i + 2 :] = poses[:, i + 1 : i + 2]
            break
    return Rollouts(controls, poses, valid)


@dataclass(frozen=True)
class Choice:
    control: tuple[float, float, float]
    steps: int
    end: tuple[float, float, float]
    distance: float


def _triple(v: Vec) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def directed_choice(
    rollouts: Rollouts, durations: NDArray[np.int64], target: Vec, rotation_weight: float
) -> Choice | None:
    """Algorithm 3.1: of the candidates, the one predicted to end closest to the target (each repeated its
    drawn duration, cut where it stops being valid), if it ends closer than the start is (the algorithm's
    bestDistance starts there). None if no valid candidate gets closer."""
    steps = np.minimum(durations, rollouts.valid_steps)
    usable = steps > 0
    if not usable.any():
        return None
    ends = rollouts.poses[np.arange(len(steps)), steps]
    d = se2_distances(ends, target, rotation_weight)
    d[~usable] = np.inf
    i = int(np.argmin(d))
    if not d[i] < se2_distances(rollouts.poses[i, :1], target, rotation_weight)[0]:
        return None
    return Choice(_triple(rollouts.controls[i]), int(steps[i]), _triple(ends[i]), float(d[i]))


def steered_choice(
    rollouts: Rollouts, target: Vec, threshold: float, rotation_weight: float, extend: bool
) -> Choice | None:
    """Algorithm 3.3: each candidate push repeated while the distance to the target keeps shrinking; the first
    whose sequence comes within `threshold` of the target is the steered control, its duration the number of
    pushes. None when none does, unless `extend`: then the candidate that got closest (an RRT 'extend' rather
    than the thesis's 'connect')."""
    k, n, _ = rollouts.poses.shape
    d = se2_distances(rollouts.poses.reshape(-1, 3), target, rotation_weight).reshape(k, n)
    shrinking = np.cumprod(np.diff(d, axis=1) <= 0, axis=1).astype(bool)  # (k, n - 1): still getting closer
    valid = np.arange(1, n)[None, :] <= rollouts.valid_steps[:, None]
    allowed = shrinking & valid
    run = allowed.sum(axis=1)  # pushes repeated before the distance grows (or a push is invalid)
    if not run.any():
        return None
    best = d[np.arange(k), run]
    best[run == 0] = np.inf
    reached = np.flatnonzero(best < threshold)
    if len(reached):
        i = int(reached[0])
    elif extend:
        i = int(np.argmin(best))
        if not np.isfinite(best[i]):
            return None
    else:
        return None
    end = rollouts.poses[i, run[i]]
    return Choice(_triple(rollouts.controls[i]), int(run[i]), _triple(end), float(best[i]))
