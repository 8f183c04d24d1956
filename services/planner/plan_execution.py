"""Closing the loop (thesis 3.5): greedy distance minimisation (algorithm 3.4), plan-based MPC (3.5) and
multi-step MPC (3.6), plus open-loop execution of one plan for comparison (thesis figure 5.13). Each pushes
through a `CellLink` (the robot and camera services over the bus, or an in-process cell in a benchmark) and
measures the box after every push.

Plan reuse (thesis chapter 6: consecutive plans are unrelated, MPC dithers around obstacles): before solving
anew, the rest of the previous plan is rolled by the model from the pose measured now; while every push of it is
still executable and it still ends near the goal, it is kept. Pure logic over the link: no bus, no sim."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from protocols.messages import PushSpec, SE2Pose
from protocols.messages.plan import ExecutionState, ExecutorName, PlannerName, PlanningStrategy
from services.planner.config import PlannerConfig
from services.planner.planning_cell import se2_distances
from services.planner.push_controls import random_controls
from services.planner.push_planner import PlannedPath, PushPlanner
from services.planner.push_rollouts import PushModel, directed_choice, roll_out
from services.planner.spread_margins import quantile_factor
from services.runtime.link_error import LinkError

Vec = NDArray[np.float64]
#: escape pushes in a row before an execution gives up (the box stuck where no push frees it)
MAX_ESCAPES_IN_A_ROW = 5


class CellLink(Protocol):
    def localize(self) -> SE2Pose: ...

    def push(self, object_pose: SE2Pose, push: PushSpec) -> None: ...


@dataclass
class ExecutionRecord:
    executor: ExecutorName
    strategy: PlanningStrategy
    planner: PlannerName
    goal: Vec
    reached: bool = False
    reason: str = ""
    trajectory: list[Vec] = field(default_factory=list)  # measured poses: start, then after each push
    predicted: list[Vec] = field(default_factory=list)  # what the executed plan promised after each push
    plans: list[PlannedPath] = field(default_factory=list)  # every plan used (solved or kept)
    solve_times_s: list[float] = field(default_factory=list)  # every OMPL solve, failed ones too
    #: every time the executor needed a new plan and solved for it: all its attempts together, failed ones too
    plan_times_s: list[float] = field(default_factory=list)
    failed_solves_count: int = 0
    reused_plans_count: int = 0
    failed_pushes_count: int = 0
    escapes_count: int = 0  # pushes away from an obstacle the box was measured too near to plan from
    guarded_count: int = 0  # plans left because their next push, from the pose measured, was predicted unsafe
    pushes_count: int = 0  # pushes the robot made (the trajectory lacks the last if its localisation failed)
    model_switches_count: int = 0  # new model versions taken up between plans
    #: plans made at spread_fallback_confidence_ratio: none kept the clearance at spread_confidence_ratio
    fallback_plans_count: int = 0

    def final_distance(self, rotation_weight: float) -> float:
        if not self.trajectory:
            return float("inf")
        return float(se2_distances(self.trajectory[-1][None], self.goal, rotation_weight)[0])


Progress = Callable[[ExecutionState, ExecutionRecord, str], None]


def _pose(p: SE2Pose) -> Vec:
    return np.array(p.as_tuple())


class PlanExecutor:
    """Runs one executor from where the box is now to `goal`; every loop is bounded by `max_pushes_count`."""

    def __init__(
        self,
        planner: PushPlanner,
        link: CellLink,
        config: PlannerConfig,
        progress: Progress = lambda state, record, message: None,
        model_source: Callable[[], PushModel] | None = None,
    ) -> None:
        """`model_source`: the model announced now (the node's newest); an execution takes it up between plans,
        never while following one (each plan is the promise of one model version)."""
        self.planner, self.link, self.config, self.progress = planner, link, config, progress
        self.model_source = model_source
        self._primary = planner  # at the configured confidence; self.planner is a fallback while one is followed

    def run(
        self,
        executor: ExecutorName,
        goal: Vec | tuple[float, float, float],
        strategy: PlanningStrategy | None = None,
        planner: PlannerName | None = None,
        max_pushes_count: int | None = None,
        reuse_plans: bool | None = None,
    ) -> ExecutionRecord:
        cfg = self.config
        record = ExecutionRecord(executor, strategy or cfg.strategy, planner or cfg.planner, np.asarray(goal, float))
        self.max_pushes = max_pushes_count or cfg.max_pushes_count
        self.planner = self._primary  # a run that ended on a fallback plan leaves none behind
        self._escapes_in_a_row = 0
        self.reuse = cfg.reuse_plans if reuse_plans is None else reuse_plans
        self.progress("localizing", record, "")
        try:
            record.trajectory.append(_pose(self.link.localize()))
            {"greedy": self._greedy, "mpc": self._mpc, "multi_step": self._multi_step, "open_loop": self._open_loop}[
                executor
            ](record)
        except LinkError as exc:
            record.reason = str(exc)
        record.reached = record.final_distance(cfg.rotation_weight_m_per_rad) <= cfg.goal_threshold_m
        if record.reached:
            record.reason = ""
        elif not record.reason:
            record.reason = f"not within {cfg.goal_threshold_m} of the goal after {record.pushes_count} pushes"
        self.progress("reached" if record.reached else "failed", record, record.reason)
        return record

    # --- helpers -----------------------------------------------------------------------------------------------
    def _distance(self, record: ExecutionRecord) -> float:
        return record.final_distance(self.config.rotation_weight_m_per_rad)

    def _done(self, record: ExecutionRecord) -> bool:
        return self._distance(record) <= self.config.stop_threshold_m or record.pushes_count >= self.max_pushes

    def _push(self, record: ExecutionRecord, control: Vec, predicted: Vec) -> None:
        spec = self.planner.model.controls.push_spec(control)
        pose = SE2Pose.of(*record.trajectory[-1])
        self.progress("pushing", record, "")
        try:
            self.link.push(pose, spec)
            record.pushes_count += 1
        except LinkError:
            record.failed_pushes_count += 1
            if record.failed_pushes_count > 3:
                raise
        record.trajectory.append(_pose(self.link.localize()))
        record.predicted.append(np.asarray(predicted, dtype=float))

    def _take_up_new_model(self, record: ExecutionRecord) -> None:
        self.planner = self._primary  # each new plan tries the configured confidence first
        model = self.model_source() if self.model_source is not None else None
        if model is not None and model is not self.planner.model:
            self.planner = self._primary = self.planner.with_model(model)
            record.model_switches_count += 1
            self.progress("planning", record, f"model {model.predictor.model_id} from here on")

    def _fallback(self) -> PushPlanner | None:
        """The planner at spread_fallback_confidence_ratio, when one is set below the configured confidence and
        the model has a spread (a point model plans at the clearance alone: no lower confidence to fall to)."""
        cfg, model = self.config, self.planner.model
        ratio = cfg.spread_fallback_confidence_ratio
        if not model.spread_aware or not 0.5 <= ratio < cfg.spread_confidence_ratio:
            return None
        return self.planner.with_model(model.with_spread_factor(quantile_factor(ratio, model.predictor.tail_dof)))

    def _new_plan(self, record: ExecutionRecord) -> PlannedPath | None:
        """A plan from the pose now, by the model announced now: the kept rest of the last one (rolled by that
        model), or a solve (up to plan_attempts_count); an inexact one only if it ends nearer the goal than the box
        is. None if there is none."""
        cfg = self.config
        self._take_up_new_model(record)
        start = record.trajectory[-1]
        if self.reuse and record.plans:
            kept = self._kept(record, start)
            if kept is not None:
                record.reused_plans_count += 1
                record.plans.append(kept)
                return kept
        if not self.planner.cell.valid_poses(start[None])[0]:
            escape = self.planner.escape(start, record.goal)  # too near an obstacle or the edge to plan from
            if escape is not None:
                record.escapes_count += 1
                self._escapes_in_a_row += 1
                if self._escapes_in_a_row > MAX_ESCAPES_IN_A_ROW:
                    raise LinkError(f"{MAX_ESCAPES_IN_A_ROW} escape pushes did not get the box clear to plan from")
                record.plans.append(escape)
            return escape
        self._escapes_in_a_row = 0
        self.progress("planning", record, "")
        attempts_s: list[float] = []
        best = self._solve(record, start, attempts_s)
        fallback = self._fallback() if best is None else None
        if fallback is not None:
            self.planner = fallback
            best = self._solve(record, start, attempts_s)
            if best is None:
                self.planner = self._primary
            else:
                record.fallback_plans_count += 1
                self.progress("planning", record, f"no plan keeps the clearance at {cfg.spread_confidence_ratio:g}: "
                              f"this one at {cfg.spread_fallback_confidence_ratio:g}")  # fmt: skip
        record.plan_times_s.append(sum(attempts_s))
        if best is not None:
            record.plans.append(best)
        return best

    def _solve(self, record: ExecutionRecord, start: Vec, attempts_s: list[float]) -> PlannedPath | None:
        """Up to plan_attempts_count solves by the planner now (each one's time added to `attempts_s`); the exact
        plan, else the inexact one that ends nearest the goal if nearer than the box is; None if neither."""
        cfg = self.config
        best: PlannedPath | None = None
        for _ in range(cfg.plan_attempts_count):
            try:
                path = self.planner.plan(start, record.goal, record.strategy, record.planner)
            except ValueError as exc:
                raise LinkError(f"cannot plan from {np.round(start, 3).tolist()}: {exc}") from None
            record.solve_times_s.append(path.planning_time_s)
            attempts_s.append(path.planning_time_s)
            if path.exact and path.pushes_count:
                best = path
                break
            record.failed_solves_count += 1
            if path.pushes_count and (best is None or path.end_distance(1.0) < best.end_distance(1.0)):
                best = path
        if (
            best is not None
            and not best.exact
            and best.end_distance(cfg.rotation_weight_m_per_rad) >= self._distance(record)
        ):
            best = None
        return best

    def _kept(self, record: ExecutionRecord, start: Vec) -> PlannedPath | None:
        last = record.plans[-1]
        rest = last.controls[last.executed_count :]
        if not len(rest):
            return None
        p = self.planner
        path = p.rolled(last.strategy, last.planner, start, record.goal, rest, exact=False)
        if not p.still_valid(path):
            return None
        if path.end_distance(self.config.rotation_weight_m_per_rad) > self.config.reuse_tolerance_m:
            return None
        path.reused = True
        return path

    def _follow(
        self, record: ExecutionRecord, path: PlannedPath, steps: int, deviation: float | None, look: bool = True
    ) -> None:
        """Execute up to `steps` pushes of `path`; stop early when the box is at the goal (if `look`) or more
        than `deviation` from where the plan said it would be."""
        for i in range(min(steps, path.pushes_count)):
            if record.pushes_count >= self.max_pushes or (look and self._done(record)):
                return
            if look and i > 0 and not self._safe_from_here(record, path.controls[i]):
                record.guarded_count += 1
                return  # the plan's next push, from where the box is, would bring it too near: plan again
            self._push(record, path.controls[i], path.poses[i + 1])
            path.executed_count = i + 1
            if deviation is not None:
                off = se2_distances(
                    record.trajectory[-1][None], path.poses[i + 1], self.config.rotation_weight_m_per_rad
                )
                if off[0] > deviation:
                    return

    def _safe_from_here(self, record: ExecutionRecord, control: Vec) -> bool:
        """The collision guard (beyond the thesis, whose multi-step MPC pushed boxes into obstacles): a plan's
        next push is made only if, from the pose measured now, it is executable and the model predicts it
        leaves the box valid (clear of obstacles by the clearance, on the table)."""
        p = self.planner
        here = record.trajectory[-1][None]
        c = control[None]
        after = p.rolled(record.strategy, record.planner, record.trajectory[-1], record.goal, c, exact=False).poses[1:]
        margins = p.model.margins_m(c, here)
        return bool(p.cell.clear_pushes(here, p.model.controls.pushes(c))[0] and p.cell.valid_poses(after, margins)[0])

    # --- the executors -----------------------------------------------------------------------------------------
    def _greedy(self, record: ExecutionRecord) -> None:
        """Algorithm 3.4: the directed push (k samples, one push) that brings the box closest to the goal."""
        p, cfg = self.planner, self.config
        stuck = 0
        while not self._done(record):
            start = record.trajectory[-1]
            candidates = random_controls(p.rng, cfg.samples_count)
            rollouts = roll_out(p.model, p.cell, start, candidates, 1)
            weight = cfg.spread_preference_weight if p.model.spread_aware else 0.0
            choice = directed_choice(
                rollouts, np.ones(len(candidates), dtype=np.int64), record.goal, cfg.rotation_weight_m_per_rad, weight
            )
            if choice is None:
                stuck += 1
                if stuck >= cfg.plan_attempts_count:
                    record.reason = "greedy: no push is predicted to bring the box closer (a local minimum)"
                    return
                continue
            stuck = 0
            self._push(record, np.array(choice.control), np.array(choice.end))

    def _mpc(self, record: ExecutionRecord) -> None:
        """Algorithm 3.5: plan, execute the first push, measure, plan again."""
        while not self._done(record):
            path = self._new_plan(record)
            if path is None:
                record.reason = "no plan found from the pose now"
                return
            self._follow(record, path, 1, None)

    def _multi_step(self, record: ExecutionRecord) -> None:
        """Algorithm 3.6: execute a plan push by push until the box is more than the deviation threshold from
        the pose the plan predicted, then plan again."""
        while not self._done(record):
            path = self._new_plan(record)
            if path is None:
                record.reason = "no plan found from the pose now"
                return
            self._follow(record, path, path.pushes_count, self.config.deviation_threshold_m)

    def _open_loop(self, record: ExecutionRecord) -> None:
        """One plan executed to its end without looking (the box is measured only to record where it went)."""
        self.reuse = False
        path = self._new_plan(record)
        if path is None:
            record.reason = "no plan found"
            return
        self._follow(record, path, path.pushes_count, None, look=False)
