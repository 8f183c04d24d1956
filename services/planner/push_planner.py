"""Push planning on OMPL's control planners (thesis 3.4): the SE(2) state space bounded by the table, the
three-value control space of 3.4.1, durations counted in pushes, and the four strategies of 3.4.2-3.4.3:

| strategy | OMPL pieces |
|---|---|
| random   | the default propagator (one predicted push per step) and uniform controls (`sampleNext`) |
| directed | a `DirectedControlSampler` whose `sampleTo` predicts k pushes in one batch, keeps the closest (3.1) |
| steered  | the same place, repeating each candidate while it gets closer (3.3; OMPL's Python `steer` is unusable) |
| chained  | k candidates near the previous push's approach point, directed choice (3.2) |

KPIECE1 and SST (comparisons) use the default propagator with the random or chained control sampler. After a
custom `sampleTo` RRT adds the state it was handed without asking anything else, so the samplers check the
box and the pusher themselves (`PlanningCell`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from protocols.messages import PlanTree, PushSpec, SE2Pose
from protocols.messages.plan import MAX_TREE_VERTICES, PlannerName, PlanningStrategy
from protocols.se2 import compose_arrays, wrap_angle
from services.planner.config import PlannerConfig
from services.planner.ompl_bindings import ob, oc, ou
from services.planner.planning_cell import PlanningCell, se2_distances
from services.planner.push_controls import chained_controls, random_controls
from services.planner.push_rollouts import Choice, PushModel, directed_choice, roll_out, steered_choice

Vec = NDArray[np.float64]
#: a pose outside every table: how the propagator marks a push the robot cannot make
OFF_TABLE_M = 1e3


@dataclass
class PlannedPath:
    """A solve's outcome: the pushes (each tree edge's control repeated its duration), the poses the model
    predicts after each, the tree, and what it cost."""

    strategy: PlanningStrategy
    planner: PlannerName
    start: Vec
    goal: Vec
    controls: Vec  # (n, 3), one row per push
    poses: Vec  # (n + 1, 3): start, then after each push
    exact: bool
    planning_time_s: float
    tree: PlanTree | None
    predictions_count: int
    segments_count: int
    reused: bool = False
    specs: list[PushSpec] = field(default_factory=list)
    model_id: str = ""  # the model version that predicted it
    executed_count: int = 0  # pushes of it an executor has made

    @property
    def pushes_count(self) -> int:
        return len(self.controls)

    def end_distance(self, rotation_weight: float) -> float:
        return float(se2_distances(self.poses[-1:], self.goal, rotation_weight)[0])


def _read(state: ob.State) -> Vec:
    return np.array([state.getX(), state.getY(), state.getYaw()])


def _write(state: ob.State, pose: Vec | tuple[float, float, float]) -> None:
    state.setX(float(pose[0]))
    state.setY(float(pose[1]))
    state.setYaw(float(wrap_angle(float(pose[2]))))


class _Controls(oc.ControlSampler):
    """Uniform controls (random), or controls near the previous push's approach (chained), for OMPL's own
    directed sampler with k = 1 (RRT's random strategy) and for KPIECE1 and SST."""

    def __init__(self, space: oc.ControlSpace, rng: np.random.Generator, chain_spread: float | None) -> None:
        super().__init__(space)
        self.rng, self.chain_spread = rng, chain_spread

    def _fill(self, control: oc.Control, previous: oc.Control | None) -> None:
        prev = None if previous is None else (previous[0], previous[1], previous[2])
        if self.chain_spread is not None and prev is not None and any(prev):
            c = chained_controls(self.rng, 1, prev[0], self.chain_spread)[0]
        else:
            c = random_controls(self.rng, 1)[0]
        control[0], control[1], control[2] = float(c[0]), float(c[1]), float(c[2])

    def sample(self, control: oc.Control, state: ob.State | None = None) -> None:
        self._fill(control, None)

    def sampleNext(self, control: oc.Control, previous: oc.Control, state: ob.State | None = None) -> None:
        self._fill(control, previous)


class _BatchedSampler(oc.DirectedControlSampler):
    """`sampleTo` for the directed, chained and steered strategies: k candidates predicted in one batch."""

    def __init__(self, si: oc.SpaceInformation, planner: PushPlanner, strategy: PlanningStrategy) -> None:
        super().__init__(si)
        self.planner, self.strategy = planner, strategy

    def sampleTo(self, control: oc.Control, previous: oc.Control, source: ob.State, dest: ob.State) -> int:
        p = self.planner
        cfg = p.config
        start, target = _read(source), _read(dest)
        prev = (previous[0], previous[1], previous[2])
        k = cfg.samples_count
        if self.strategy == "chained" and any(prev):
            candidates = chained_controls(p.rng, k, prev[0], cfg.chain_spread_ratio)
        else:
            candidates = random_controls(p.rng, k)
        if self.strategy == "steered":
            rollouts = roll_out(p.model, p.cell, start, candidates, cfg.max_control_duration_count)
            choice = steered_choice(
                rollouts, target, cfg.goal_threshold_m, cfg.rotation_weight_m_per_rad, cfg.steer_extend
            )
        else:
            choice = self._directed(start, target, candidates)
            if choice is None and self.strategy == "chained" and any(prev) and cfg.chain_fallback:
                choice = self._directed(start, target, random_controls(p.rng, k))
        if choice is None:
            return 0
        control[0], control[1], control[2] = choice.control
        _write(dest, choice.end)
        return int(choice.steps)

    def _directed(self, start: Vec, target: Vec, candidates: Vec) -> Choice | None:
        p = self.planner
        cfg = p.config
        durations = p.rng.integers(1, cfg.max_control_duration_count + 1, size=len(candidates))
        rollouts = roll_out(p.model, p.cell, start, candidates, int(durations.max()))
        weight = cfg.spread_preference_weight if p.model.spread_aware else 0.0
        return directed_choice(rollouts, durations, target, cfg.rotation_weight_m_per_rad, weight)


class _Propagator(oc.StatePropagator):
    """One predicted push per step (propagation step size 1: durations are push counts, thesis 3.4.2). A push
    the robot could not make leaves the box off the table, which the validity checker refuses."""

    def __init__(self, si: oc.SpaceInformation, planner: PushPlanner) -> None:
        super().__init__(si)
        self.planner = planner

    def propagate(self, state: ob.State, control: oc.Control, duration: float, result: ob.State) -> None:
        p = self.planner
        c = (control[0], control[1], control[2])
        pose = _read(state)
        posed = p.model.takes_pose
        transform = None if posed else np.array(p.model.transform_one(c))
        inputs = p.model.controls.pushes(np.array(c))
        for _ in range(max(1, round(duration))):
            if not p.cell.clear_pushes(pose[None], inputs)[0]:
                _write(result, (OFF_TABLE_M, OFF_TABLE_M, 0.0))
                return
            step = np.array(p.model.transform_one(c, pose)) if transform is None else transform
            margin = p.model.margin_one(c, pose) if p.model.spread_aware else 0.0
            pose = compose_arrays(pose, step)
            if margin and not p.cell.valid_poses(pose[None], np.array([margin]))[0]:
                _write(result, (OFF_TABLE_M, OFF_TABLE_M, 0.0))  # too near an obstacle for this push's spread
                return
        _write(result, pose)

    def canPropagateBackward(self) -> bool:
        return False

    def canSteer(self) -> bool:
        return False  # True makes OMPL call steer() endlessly; steering lives in the directed sampler


class PushPlanner:
    """Plans pushes for one model and one cell; `plan()` may be called again and again (MPC)."""

    def __init__(self, model: PushModel, cell: PlanningCell, config: PlannerConfig, seed: int = 1) -> None:
        self.model, self.cell, self.config = model, cell, config
        self.rng = np.random.default_rng(seed)

    def with_cell(self, cell: PlanningCell) -> PushPlanner:
        other = PushPlanner(self.model, cell, self.config)
        other.rng = self.rng
        return other

    def with_model(self, model: PushModel) -> PushPlanner:
        """The same cell and random stream with another model (a new version, taken up between plans)."""
        other = PushPlanner(model, self.cell, self.config)
        other.rng = self.rng
        return other

    def _setup(self, strategy: PlanningStrategy, planner: PlannerName) -> tuple[oc.SimpleSetup, oc.SpaceInformation]:
        cfg = self.config
        space = ob.SE2StateSpace()
        bounds = ob.RealVectorBounds(2)
        x0, x1, y0, y1 = self.cell.bounds_m
        bounds.setLow(0, x0)
        bounds.setHigh(0, x1)
        bounds.setLow(1, y0)
        bounds.setHigh(1, y1)
        space.setBounds(bounds)
        cspace = oc.RealVectorControlSpace(space, 3)
        cbounds = ob.RealVectorBounds(3)
        cbounds.setLow(0.0)
        cbounds.setHigh(1.0)
        cspace.setBounds(cbounds)
        chain = cfg.chain_spread_ratio if strategy == "chained" else None
        self._sampler_refs: list[object] = []

        def control_sampler(cs: oc.ControlSpace) -> oc.ControlSampler:
            s = _Controls(cs, self.rng, chain)
            self._sampler_refs.append(s)  # OMPL holds a pointer; Python must keep the object alive
            return s

        cspace.setControlSamplerAllocator(oc.ControlSamplerAllocator(control_sampler))
        ss = oc.SimpleSetup(cspace)
        si = ss.getSpaceInformation()
        cell = self.cell
        ss.setStateValidityChecker(ob.StateValidityCheckerFn(lambda s: bool(cell.valid_poses(_read(s)[None])[0])))
        propagator = _Propagator(si, self)
        self._sampler_refs.append(propagator)
        ss.setStatePropagator(propagator)
        si.setPropagationStepSize(1.0)
        si.setMinMaxControlDuration(1, cfg.max_control_duration_count)
        if planner == "RRT":
            if strategy != "random":

                def directed(space_info: oc.SpaceInformation) -> oc.DirectedControlSampler:
                    s = _BatchedSampler(space_info, self, strategy)
                    self._sampler_refs.append(s)
                    return s

                si.setDirectedControlSamplerAllocator(oc.DirectedControlSamplerAllocator(directed))
            rrt = oc.RRT(si)
            rrt.setGoalBias(cfg.goal_bias_ratio)
            rrt.setIntermediateStates(cfg.intermediate_states)
            ss.setPlanner(rrt)
        elif strategy in ("directed", "steered"):
            raise ValueError(
                f"{planner} explores with the default propagator and a control sampler: strategy random or "
                f"chained, not {strategy} (thesis 3.4.2: only RRT uses directed exploration)"
            )
        elif planner == "KPIECE1":
            ss.setPlanner(oc.KPIECE1(si))
        elif planner == "SST":
            ss.setPlanner(oc.SST(si))
        else:
            raise ValueError(f"unknown planner {planner!r}: RRT, KPIECE1 or SST")
        return ss, si

    def plan(
        self,
        start: Vec | tuple[float, float, float],
        goal: Vec | tuple[float, float, float],
        strategy: PlanningStrategy | None = None,
        planner: PlannerName | None = None,
        time_limit_s: float | None = None,
        include_tree: bool = True,
    ) -> PlannedPath:
        """One solve from `start` to `goal`. Raises ValueError for a start or goal the box cannot be at."""
        cfg = self.config
        strategy = strategy or cfg.strategy
        planner = planner or cfg.planner
        start_a, goal_a = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        for name, pose in (("start", start_a), ("goal", goal_a)):
            if pose.shape != (3,) or not np.isfinite(pose).all():
                raise ValueError(f"the {name} pose must be three finite numbers, got {pose.tolist()}")
        if not self.cell.valid_poses(goal_a[None])[0]:
            raise ValueError(f"the goal {goal_a.round(3).tolist()} is off the table or too near an obstacle")
        t0 = time.perf_counter()
        predictions0 = self.model.predictions_count
        ss, si = self._setup(strategy, planner)
        space = ss.getStateSpace()
        s, g = ob.State(space), ob.State(space)
        _write(s(), start_a)
        _write(g(), goal_a)
        ss.setStartAndGoalStates(s, g, cfg.stop_threshold_m)
        ss.setup()
        ss.solve(time_limit_s or cfg.plan_time_limit_s)
        exact = bool(ss.haveExactSolutionPath())
        controls: list[Vec] = []
        segments = 0
        if ss.haveSolutionPath():
            path = ss.getSolutionPath()
            segments = path.getControlCount()
            for i in range(segments):
                c = path.getControl(i)
                controls += [np.array([c[0], c[1], c[2]])] * max(1, round(path.getControlDuration(i)))
        tree = self._tree(ss, si) if include_tree else None
        elapsed = time.perf_counter() - t0
        result = self.rolled(strategy, planner, start_a, goal_a, np.array(controls).reshape(-1, 3), exact, elapsed)
        result.tree = tree
        result.predictions_count = self.model.predictions_count - predictions0
        result.segments_count = segments
        ss.clear()
        self._sampler_refs = []
        return result

    def rolled(
        self,
        strategy: PlanningStrategy,
        planner: PlannerName,
        start: Vec,
        goal: Vec,
        controls: Vec,
        exact: bool,
        planning_time_s: float = 0.0,
    ) -> PlannedPath:
        """A path of these controls from `start` as the model predicts it (the poses a plan promises)."""
        poses = self.model.path(start, controls)
        return PlannedPath(
            strategy=strategy,
            planner=planner,
            start=np.asarray(start, dtype=float),
            goal=np.asarray(goal, dtype=float),
            controls=controls,
            poses=poses,
            exact=exact,
            planning_time_s=planning_time_s,
            tree=None,
            predictions_count=0,
            segments_count=0,
            specs=[self.model.controls.push_spec(c) for c in controls],
            model_id=self.model.predictor.model_id,
        )

    def escape(self, start: Vec, goal: Vec) -> PlannedPath | None:
        """One push for a box measured too near an obstacle or the edge to plan from (OMPL refuses an invalid
        start): of k executable pushes, the one predicted to end valid and nearest the goal, else the one that
        gains the most room (thesis 5.4: push the object away from obstacles that are too close). None if no
        push is executable or none gains room."""
        cfg = self.config
        candidates = random_controls(self.rng, 2 * cfg.samples_count)
        inputs = self.model.controls.pushes(candidates)
        ends = compose_arrays(np.broadcast_to(start, (len(candidates), 3)), self.model.transforms(candidates, start))
        clear = self.cell.clear_pushes(np.broadcast_to(start, (len(candidates), 3)), inputs)
        if not clear.any():
            return None
        slack = self.cell.pose_slack_m(ends)
        valid = clear & self.cell.valid_poses(ends, self.model.margins_m(candidates, start))
        if valid.any():
            d = se2_distances(ends, goal, cfg.rotation_weight_m_per_rad)
            i = int(np.argmin(np.where(valid, d, np.inf)))
        else:
            i = int(np.argmax(np.where(clear, slack, -np.inf)))
            if slack[i] <= self.cell.pose_slack_m(np.asarray(start)[None])[0]:
                return None
        return self.rolled(
            "directed", "RRT", np.asarray(start, float), np.asarray(goal, float), candidates[i : i + 1], False
        )

    def still_valid(self, path: PlannedPath) -> bool:
        """Whether every push of a (re-rolled) path is executable and keeps the box valid."""
        if not len(path.controls):
            return False
        inputs = self.model.controls.pushes(path.controls)
        margins = self.model.margins_m(path.controls, path.poses[:-1] if self.model.takes_pose else None)
        return bool(
            self.cell.clear_pushes(path.poses[:-1], inputs).all()
            and self.cell.valid_poses(path.poses[1:], margins).all()
        )

    @staticmethod
    def _tree(ss: oc.SimpleSetup, si: oc.SpaceInformation) -> PlanTree:
        data = oc.PlannerData(si)
        ss.getPlannerData(data)
        n = min(data.numVertices(), MAX_TREE_VERTICES)
        poses, parents = [], [-1] * n
        for i in range(n):
            st = data.getVertex(i).getState()
            poses.append((float(st.getX()), float(st.getY()), float(wrap_angle(st.getYaw()))))
        for i in range(n):
            out = ou.vectorUint()
            data.getEdges(i, out)
            for j in out:
                if j < n:
                    parents[j] = i
        return PlanTree(poses=tuple(poses), parents=tuple(parents))


def pose_of(pose: SE2Pose) -> Vec:
    return np.array(pose.as_tuple())
