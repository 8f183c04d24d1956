"""Predicting where pushes take the box, many at once, and the choices the sampling strategies make from those
predictions (thesis 3.4.3): the directed choice of algorithm 3.1 (and 3.2, whose candidates are chained), the
steering of algorithm 3.3. One batched model call per sampling call; single pushes go through the predictor's
cache. A model that takes the box's pose is asked at every step from where the box has got to. Pure: a predictor
and a planning cell in, arrays out."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from protocols.model_artifact import pose_inputs
from protocols.push_predictor import PushPredictor
from protocols.se2 import compose_arrays
from services.planner.planning_cell import PlanningCell, se2_distances
from services.planner.push_controls import ControlMap
from services.planner.spread_margins import one_sigma_reach_m

#: pushes whose spread the propagator keeps (a thesis-input model's spread depends on the push alone)
SPREAD_CACHE_SIZE = 100_000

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
    #: the chance constraint's quantile factor (`spread_margins.quantile_factor`); 0: the clearance is fixed
    spread_factor: float = 0.0
    _reach_cache: dict[tuple[float, ...], float] = field(default_factory=dict, repr=False)

    @property
    def takes_pose(self) -> bool:
        return self.predictor.takes_pose

    @property
    def spread_aware(self) -> bool:
        """Whether the clearance grows with each push's predicted spread: on, and a model that has one."""
        return self.spread_factor > 0 and self.predictor.has_uncertainty

    @property
    def half_diagonal_m(self) -> float:
        f = self.controls.footprint
        return float(np.hypot(f.length_m, f.width_m)) / 2

    def with_spread_factor(self, factor: float) -> PushModel:
        """The same model at another confidence (its reach cache shared: the reach does not depend on it)."""
        return PushModel(self.predictor, self.controls, spread_factor=factor, _reach_cache=self._reach_cache)

    def reach_m(self, controls: Vec, starts: Vec | None = None) -> Vec:
        """(n,) how far each push may leave the box's edge from where it is predicted, 1 sigma (zeros when not
        `spread_aware`): `spread_margins.one_sigma_reach_m` of the model's covariance."""
        c = np.atleast_2d(np.asarray(controls, dtype=float))
        if not self.spread_aware:
            return np.zeros(len(c))
        _, cov = self.predictor.predict_distribution(self.inputs(c, starts))
        return one_sigma_reach_m(cov, self.half_diagonal_m)

    def margins_m(self, controls: Vec, starts: Vec | None = None) -> Vec:
        """(n,) the extra clearance each push needs at the configured confidence."""
        return self.spread_factor * self.reach_m(controls, starts)

    def margin_one(self, control: tuple[float, float, float], start: Vec | None = None) -> float:
        """One push's extra clearance, cached for a thesis-input model (the propagator repeats pushes)."""
        if not self.spread_aware:
            return 0.0
        if self.takes_pose:
            return float(self.margins_m(np.asarray(control)[None], start)[0])
        key = tuple(float(v) for v in control)
        reach = self._reach_cache.get(key)
        if reach is None:
            if len(self._reach_cache) >= SPREAD_CACHE_SIZE:
                self._reach_cache.clear()
            reach = self._reach_cache[key] = float(self.reach_m(np.asarray(control)[None])[0])
        return self.spread_factor * reach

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
    #: (k,) each candidate's 1-sigma reach (`PushModel.reach_m`; its first push's for a pose model); zeros when
    #: the planner is not spread-aware
    reach_m: Vec = field(default_factory=lambda: np.zeros(0))


def roll_out(model: PushModel, cell: PlanningCell, start: Vec, controls: Vec, steps: int) -> Rollouts:
    """Each control repeated up to `steps` times from `start`: one model call for a thesis-input model (the
    same transform at every step), one per step for a pose model (from where each candidate has got to). A
    spread-aware model's pushes must leave the box clear by the clearance plus their margin."""
    transforms = None if model.takes_pose else model.transforms(controls)
    reach = model.reach_m(controls, None if not model.takes_pose else np.asarray(start, dtype=float))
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
        margins = model.spread_factor * (reach if i == 0 or not model.takes_pose else
                                         model.reach_m(controls, poses[:, i]))  # fmt: skip
        alive &= cell.clear_pushes(poses[:, i], inputs) & cell.valid_poses(nxt, margins)
        valid += alive
        if not alive.any():
            poses[:, i + 2 :] = poses[:, i + 1 : i + 2]
            break
    return Rollouts(controls, poses, valid, reach)


@dataclass(frozen=True)
class Choice:
    control: tuple[float, float, float]
    steps: int
    end: tuple[float, float, float]
    distance: float


def _triple(v: Vec) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def directed_choice(
    rollouts: Rollouts,
    durations: NDArray[np.int64],
    target: Vec,
    rotation_weight: float,
    spread_weight: float = 0.0,
) -> Choice | None:
    """Algorithm 3.1: of the candidates, the one predicted to end closest to the target (each repeated its
    drawn duration, cut where it stops being valid), if it ends closer than the start is (the algorithm's
    bestDistance starts there). None if no valid candidate gets closer. With `spread_weight`, a candidate's
    distance counts its end's 1-sigma reach (sqrt(pushes) times one push's) times the weight as well: of
    pushes making equal progress, the one the model is surer of."""
    steps = np.minimum(durations, rollouts.valid_steps)
    usable = steps > 0
    if not usable.any():
        return None
    ends = rollouts.poses[np.arange(len(steps)), steps]
    d = se2_distances(ends, target, rotation_weight)
    d[~usable] = np.inf
    score = d
    if spread_weight > 0 and len(rollouts.reach_m) == len(d) and rollouts.reach_m.any():
        score = d + spread_weight * rollouts.reach_m * np.sqrt(np.maximum(steps, 1))
    i = int(np.argmin(score))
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
