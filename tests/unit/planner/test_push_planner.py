"""Each strategy of thesis 3.4.2 plans with a real model artifact (N2 trained on the 400-push fixture) on OMPL's
control RRT; KPIECE1 and SST plan with the default propagator; every planned pose is valid and the plan's poses
are the model's own rollout of its pushes; a box too near the wall gets an escape push, not a crash."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config import load_lab_config
from services.planner.config import PlannerConfig
from services.planner.planner_model import push_model
from services.planner.planning_cell import PlanningCell, se2_distances
from services.planner.push_planner import PushPlanner

LAB = load_lab_config()
CFG = LAB.services["planner"]
assert isinstance(CFG, PlannerConfig)
SCENARIOS = {s.name: s for s in CFG.scenarios}
#: a bound for the plans that must be exact, not an expected time: OMPL returns at the first exact solution, and a
#: wall-clock limit is CPU time on an idle host only (two suites side by side failed a 3 s and a 10 s limit)
EXACT_BOUND_S = 120.0


def _planner(artifact, scenario: str, seed: int = 1, **changes: object) -> tuple[PushPlanner, object]:
    sc = SCENARIOS[scenario]
    cfg = CFG.model_copy(update=changes)
    cell = PlanningCell.for_lab(LAB, cfg, LAB.cell.model_copy(update={"obstacles": sc.obstacles}))
    return PushPlanner(push_model(LAB, artifact), cell, cfg, seed=seed), sc


@pytest.mark.parametrize("strategy", ["random", "directed", "steered", "chained"])
def test_each_strategy_plans_a_translation_on_rrt(planner_artifact, strategy):
    planner, sc = _planner(planner_artifact, "translate_x")
    path = planner.plan(sc.start, sc.goal, strategy, time_limit_s=EXACT_BOUND_S)
    assert path.exact and path.pushes_count > 0 and path.strategy == strategy
    assert path.end_distance(0.5) <= CFG.goal_threshold_m
    again = planner.rolled(strategy, "RRT", path.start, path.goal, path.controls, True)
    assert np.allclose(again.poses, path.poses)
    assert planner.still_valid(path)
    assert path.tree is not None and len(path.tree.poses) == len(path.tree.parents) >= 2
    assert path.tree.parents.count(-1) >= 1
    assert len(path.specs) == path.pushes_count


@pytest.mark.parametrize("strategy", ["directed", "chained"])
def test_plans_around_the_wall_never_touch_it(planner_artifact, strategy):
    planner, sc = _planner(planner_artifact, "around_obstacle")
    path = planner.plan(sc.start, sc.goal, strategy, time_limit_s=EXACT_BOUND_S)
    assert path.exact
    assert planner.cell.valid_poses(path.poses).all(), "every planned pose clear of the wall and on the table"
    assert max(path.poses[:, 1]) > -0.02 + LAB.cell.box.width_m / 2, "the box goes round the wall's top end"


@pytest.mark.parametrize(("planner_name", "strategy"), [("KPIECE1", "random"), ("SST", "chained")])
def test_kpiece_and_sst_plan_with_the_default_propagator(planner_artifact, planner_name, strategy):
    planner, sc = _planner(planner_artifact, "translate_y")
    path = planner.plan(sc.start, sc.goal, strategy, planner_name, time_limit_s=10.0)
    assert path.pushes_count > 0 and path.planner == planner_name
    assert se2_distances(path.poses[-1:], sc.goal, 0.5)[0] < se2_distances(path.poses[:1], sc.goal, 0.5)[0]
    assert planner.cell.valid_poses(path.poses).all()


def test_directed_exploration_needs_rrt(planner_artifact):
    planner, sc = _planner(planner_artifact, "translate_y")
    with pytest.raises(ValueError, match="only RRT"):
        planner.plan(sc.start, sc.goal, "steered", "KPIECE1")


def test_a_goal_in_the_wall_or_a_nan_start_is_refused(planner_artifact):
    planner, sc = _planner(planner_artifact, "around_obstacle")
    with pytest.raises(ValueError, match="goal"):
        planner.plan(sc.start, (0.0, -0.1, 0.0))
    with pytest.raises(ValueError, match="finite"):
        planner.plan((np.nan, 0.0, 0.0), sc.goal)


def test_a_box_too_near_the_wall_gets_an_escape_push(planner_artifact):
    planner, sc = _planner(planner_artifact, "around_obstacle")
    near = np.array([0.0, -0.02 + LAB.cell.box.width_m / 2 + 0.005, 0.0])  # 5 mm above the wall: inside clearance
    assert not planner.cell.valid_poses(near[None])[0]
    path = planner.escape(near, np.array(sc.goal))
    assert path is not None and path.pushes_count == 1
    assert planner.cell.pose_slack_m(path.poses[-1:])[0] > planner.cell.pose_slack_m(near[None])[0]


def test_intermediate_states_and_longer_durations_still_plan(planner_artifact):
    planner, sc = _planner(planner_artifact, "rotate_60deg", intermediate_states=True, max_control_duration_count=10)
    path = planner.plan(sc.start, sc.goal, "directed", time_limit_s=EXACT_BOUND_S)
    assert path.exact and path.end_distance(0.5) <= CFG.goal_threshold_m


@pytest.fixture(scope="module")
def pose_artifact(tmp_path_factory):
    """N1 with the box's pose as input too, trained briefly on the 400-push fixture."""
    from pathlib import Path

    from services.learner.config import LearnerConfig, TrainingProtocol
    from services.learner.model_runs import save_model, train_model
    from services.learner.training_data import load_training_data

    cfg = LearnerConfig(protocol=TrainingProtocol(epochs_count=6, train_steps_count=300))
    fixture = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"
    data = load_training_data([fixture], cfg, filtered=False).with_pose()
    return save_model(train_model("N1", data, cfg, 0), tmp_path_factory.mktemp("pose-model"), {})


@pytest.mark.parametrize("strategy", ["random", "chained"])
def test_a_pose_model_plans_and_its_plan_is_its_own_rollout(pose_artifact, strategy):
    """The propagator (random) and the batched rollouts (chained) ask the pose model at every step."""
    planner, sc = _planner(pose_artifact, "translate_x")
    assert planner.model.takes_pose
    path = planner.plan(sc.start, sc.goal, strategy, time_limit_s=EXACT_BOUND_S)
    assert path.exact and path.end_distance(0.5) <= CFG.goal_threshold_m
    again = planner.rolled(strategy, "RRT", path.start, path.goal, path.controls, True)
    assert np.allclose(again.poses, path.poses, atol=1e-9)
    assert planner.cell.valid_poses(path.poses).all()
