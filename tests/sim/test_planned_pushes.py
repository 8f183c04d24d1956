"""Closed-loop execution against the simulated cell in this process (physics with process noise, the robot's
motions, tag localisation on rendered frames): multi-step MPC brings the box round the wall to the goal without
touching it, and the scene steps without MuJoCo warnings; the in-process cell refuses what the robot refuses."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config import load_lab_config
from protocols.messages import SE2Pose
from protocols.se2 import se2_distance
from services.planner.config import PlannerConfig
from services.planner.plan_execution import PlanExecutor
from services.planner.planner_model import push_model
from services.planner.planning_cell import PlanningCell
from services.planner.push_controls import ControlMap
from services.planner.push_planner import PushPlanner
from services.tools.in_process_cell import PushRefused, in_process_cell
from services.tools.plan_bench.sim_link import InProcessLink
from tests.helpers import CAMERA_SE2_TOLERANCE_M

LAB = load_lab_config()
CFG = LAB.services["planner"]
assert isinstance(CFG, PlannerConfig)


@pytest.mark.parametrize("scenario", ["translate_x", "around_obstacle"])
def test_multi_step_mpc_reaches_the_goal_in_the_sim(planner_artifact, scenario):
    sc = next(s for s in CFG.scenarios if s.name == scenario)
    cell_cfg = LAB.cell.model_copy(update={"obstacles": sc.obstacles})
    with in_process_cell(LAB, cell_cfg) as cell:
        cell.reset_box(SE2Pose.of(*sc.start))
        link = InProcessLink(cell)
        planner = PushPlanner(push_model(LAB, planner_artifact), PlanningCell.for_lab(LAB, CFG, cell_cfg), CFG, seed=2)
        record = PlanExecutor(planner, link, CFG).run("multi_step", sc.goal, strategy="chained")
        assert record.reached, record.reason  # the executor's verdict: the camera's pose within the threshold
        truth = cell.true_pose()
        # the truth within the threshold, give or take the camera's error
        assert se2_distance(truth, SE2Pose.of(*sc.goal)) <= CFG.goal_threshold_m + CAMERA_SE2_TOLERANCE_M
        assert cell.collisions.total == 0, cell.collisions.counts  # no part touched an obstacle or the table
        assert cell.pushes_count == record.pushes_count
        assert cell.rendered.physics.warning_counts() == {}
        measured = np.array([p.as_tuple() for p in link.truth])
        assert len(measured) == record.pushes_count + 1


def test_the_in_process_cell_refuses_a_push_the_arm_cannot_reach():
    with in_process_cell(LAB) as cell:
        far = SE2Pose.of(0.0, -0.3, 0.0)  # the table's front edge: Start beyond the arm's reach at retreat height
        push = ControlMap(LAB.cell.box.footprint).push_spec(np.array([0.0, 0.5, 0.5]))  # from the -y side
        with pytest.raises(PushRefused, match=r"inverse kinematics|workspace"):
            cell.push(far, push)
        assert cell.pushes_count == 0


def test_obstacles_can_be_taken_off_the_table_and_put_back(tmp_path):
    from lab_config.cell import ObstacleConfig
    from services.sim.cell_errors import no_errors
    from services.sim.config import SimConfig
    from services.sim.physics import CellPhysics

    wall = ObstacleConfig.rectangle(0.0, 0.0, 0.06, 0.2, height_m=0.06)  # right where the box stands
    cell = LAB.cell.model_copy(update={"obstacles": (wall,)})
    physics = CellPhysics(cell, SimConfig(obstacles_on_table=False), no_errors(), tmp_path)
    hold = physics.arm_q()
    for _ in range(50):
        physics.step(hold, np.zeros(6))
    assert not physics.contacts.box_obstacle_contact() and not physics.obstacles_on_table
    physics.place_obstacles(True)
    physics.step(hold, np.zeros(6))
    assert physics.obstacles_on_table and physics.contacts.box_obstacle_contact()
    physics.place_obstacles(False)
    physics.reset_box(cell.box.start_pose)
    for _ in range(50):
        physics.step(hold, np.zeros(6))
    assert not physics.contacts.box_obstacle_contact()


def test_a_bench_run_depends_on_its_seed_alone_not_on_what_ran_before_it(planner_artifact):
    """The plan bench seeded OMPL once per worker process from whichever chunk came first, and the cell carried
    its noise, MuJoCo state and camera estimate from run to run: a run's numbers depended on scheduling. Each run
    now starts from its own seed (OMPL, the planner, the process and sensor noise, the arm, the localiser)."""
    from lab_config import DEFAULT_CONFIG
    from services.tools.plan_bench.plan_bench import BenchRun, run_chunk

    sc = next(s for s in CFG.scenarios if s.name == "translate_y")
    alone = BenchRun("translate_y", "directed", "greedy", 0)
    before = BenchRun("translate_y", "chained", "mpc", 1)
    (first,) = run_chunk(str(DEFAULT_CONFIG), str(planner_artifact), sc, [alone])
    _, second = run_chunk(str(DEFAULT_CONFIG), str(planner_artifact), sc, [before, alone])
    assert first.run == second.run == alone
    assert first.trajectory == second.trajectory and first.true_trajectory == second.true_trajectory
    assert (first.pushes, first.true_error, first.reached) == (second.pushes, second.true_error, second.reached)
