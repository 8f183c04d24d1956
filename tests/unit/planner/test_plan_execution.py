"""The executors' logic (thesis 3.5) against a stand-in cell that moves the box by the model's own prediction
plus noise (isolating the executors from the sim; the sim tests execute against the real physics): MPC and
multi-step MPC reach the goal, plan reuse keeps plans, greedy stops in the wall's local minimum, open loop never
replans, a refused push and a lost localisation end the run with a reason, every run stops at its push limit."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config import load_lab_config
from protocols.messages import PushSpec, SE2Pose
from protocols.se2 import compose_arrays
from services.planner.config import PlannerConfig
from services.planner.plan_execution import PlanExecutor
from services.planner.planner_model import push_model
from services.planner.planning_cell import PlanningCell
from services.planner.push_planner import PushPlanner
from services.runtime.link_error import LinkError

LAB = load_lab_config()
CFG = LAB.services["planner"]
assert isinstance(CFG, PlannerConfig)
SCENARIOS = {s.name: s for s in CFG.scenarios}


class ModelCell:
    """The box moves as the model predicts, plus Gaussian noise of `noise` (x, y m; yaw rad) per push."""

    def __init__(self, planner: PushPlanner, start: tuple[float, float, float], noise: float, seed: int = 0) -> None:
        self.planner, self.pose, self.noise = planner, np.array(start), noise
        self.rng = np.random.default_rng(seed)
        self.pushes: list[PushSpec] = []
        self.refuse_after: int | None = None
        self.lose_after: int | None = None

    def localize(self) -> SE2Pose:
        if self.lose_after is not None and len(self.pushes) >= self.lose_after:
            raise LinkError("localize: no settled pose")
        return SE2Pose.of(*self.pose)

    def push(self, object_pose: SE2Pose, push: PushSpec) -> None:
        if self.refuse_after is not None and len(self.pushes) >= self.refuse_after:
            raise LinkError("push refused: outside the workspace")
        self.pushes.append(push)
        row = np.array([[push.approach_x_m, push.approach_y_m, push.approach_normal_rad, push.push_angle_rad,
                         push.distance_m]])  # fmt: skip
        t = self.planner.model.predictor.predict(row)[0]
        self.pose = compose_arrays(self.pose, t + self.rng.normal(0.0, self.noise, 3))


def _setup(artifact, scenario: str, noise: float = 0.002, **changes: object):
    sc = SCENARIOS[scenario]
    cfg = CFG.model_copy(update=changes)
    cell = PlanningCell.for_lab(LAB, cfg, LAB.cell.model_copy(update={"obstacles": sc.obstacles}))
    planner = PushPlanner(push_model(LAB, artifact), cell, cfg, seed=3)
    link = ModelCell(planner, sc.start, noise)
    return PlanExecutor(planner, link, cfg), link, sc


@pytest.mark.parametrize("executor", ["mpc", "multi_step"])
def test_mpc_reaches_the_goal_round_the_wall(planner_artifact, executor):
    run, link, sc = _setup(planner_artifact, "around_obstacle")
    states = []
    run.progress = lambda state, record, message: states.append(state)
    record = run.run(executor, sc.goal)
    assert record.reached, record.reason
    assert record.final_distance(0.5) <= CFG.goal_threshold_m
    assert record.pushes_count == len(link.pushes) == len(record.predicted)
    # the clearance is a planning margin the noise may eat into; the wall itself is never entered
    touching = CFG.model_copy(update={"clearance_m": 0.0, "table_margin_m": 0.0})
    wall = PlanningCell.for_lab(
        LAB, touching, LAB.cell.model_copy(update={"obstacles": SCENARIOS["around_obstacle"].obstacles})
    )
    assert wall.valid_poses(np.array(record.trajectory)).all()
    assert states[0] == "localizing" and states[-1] == "reached" and "pushing" in states
    assert record.solve_times_s, "it planned"


def test_plan_reuse_keeps_plans_and_solves_less(planner_artifact):
    with_reuse, _, sc = _setup(planner_artifact, "translate_x")
    without, _, _ = _setup(planner_artifact, "translate_x")
    kept = with_reuse.run("mpc", sc.goal, reuse_plans=True)
    fresh = without.run("mpc", sc.goal, reuse_plans=False)
    assert kept.reached and fresh.reached
    assert kept.reused_plans_count > 0 and fresh.reused_plans_count == 0
    assert len(kept.solve_times_s) < fresh.pushes_count <= len(fresh.solve_times_s)  # a failed solve is retried


def test_greedy_stops_in_the_local_minimum_behind_the_wall(planner_artifact):
    run, _, sc = _setup(planner_artifact, "around_obstacle", noise=0.0)
    record = run.run("greedy", sc.goal)
    assert not record.reached and "local minimum" in record.reason
    assert record.pushes_count < CFG.max_pushes_count


def test_open_loop_plans_once_and_does_not_look(planner_artifact):
    run, link, sc = _setup(planner_artifact, "translate_x", noise=0.004)
    record = run.run("open_loop", sc.goal)
    assert len(record.plans) == 1 and len(record.solve_times_s) >= 1
    assert record.pushes_count == record.plans[0].pushes_count == len(link.pushes)


def test_lost_localisation_and_refused_pushes_end_the_run_with_a_reason(planner_artifact):
    run, link, sc = _setup(planner_artifact, "translate_x")
    link.lose_after = 2
    record = run.run("multi_step", sc.goal)
    assert not record.reached and "no settled pose" in record.reason and record.pushes_count == 2
    run, link, sc = _setup(planner_artifact, "translate_x")
    link.refuse_after = 1
    record = run.run("multi_step", sc.goal)
    assert not record.reached and "refused" in record.reason and record.failed_pushes_count == 4
    run, link, sc = _setup(planner_artifact, "translate_x")
    link.lose_after = 0  # not even the start is seen (it escaped the run and stopped the whole bench)
    record = run.run("multi_step", sc.goal)
    assert not record.reached and "no settled pose" in record.reason and record.pushes_count == 0


def test_every_executor_stops_at_its_push_limit(planner_artifact):
    for executor in ("greedy", "mpc", "multi_step"):
        run, link, sc = _setup(planner_artifact, "translate_x", noise=0.01)
        record = run.run(executor, sc.goal, max_pushes_count=3)
        assert record.pushes_count <= 3 and len(link.pushes) <= 3


def test_time_per_plan_holds_every_attempt_of_it(planner_artifact):
    """The bench's planning-time goal is per plan: a plan that took three solves of up to 0.05 s each costs their
    sum (per solve, each was under the limit, and a goal per solve could never fail)."""
    executor, _, sc = _setup(planner_artifact, "around_obstacle", plan_time_limit_s=0.05, plan_attempts_count=3)
    record = executor.run("mpc", sc.goal, max_pushes_count=2, reuse_plans=False)
    assert record.plan_times_s and sum(record.plan_times_s) == pytest.approx(sum(record.solve_times_s))
    assert len(record.solve_times_s) > len(record.plan_times_s), "some plans took more than one solve"
    assert max(record.plan_times_s) > max(record.solve_times_s)


def test_executions_stop_inside_the_goal_by_the_margin(planner_artifact):
    """The camera's error would leave a box measured at the threshold truly outside it: plans and executors aim
    `goal_margin_m` inside it; a margin as large as the threshold is refused."""
    run, _, sc = _setup(planner_artifact, "translate_x", goal_margin_m=0.02)
    record = run.run("multi_step", sc.goal)
    assert record.reached and record.final_distance(CFG.rotation_weight_m_per_rad) <= 0.03
    assert all(p.end_distance(CFG.rotation_weight_m_per_rad) <= 0.03 for p in record.plans if p.exact)
    with pytest.raises(ValueError, match="goal_margin_m"):
        PlannerConfig(goal_margin_m=0.05)
