"""Planning with the model's spread (issue 26): the chance constraint's quantile factor (Gaussian and the model's
Student-t), a push's 1-sigma reach from its covariance (rotation-invariant; NaN reaches everywhere), the cell's
validity with margins, rollouts and plans that keep the larger clearance a spread-aware model asks for, the
directed choice preferring the surer of two equal pushes, and an execution taking up a new model version between
plans only."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from lab_config import load_lab_config
from protocols import model_artifact as ma
from protocols.messages import ObstaclePolygon
from protocols.model_uncertainty import UncertaintySpec
from protocols.push_predictor import PushPredictor
from services.planner.config import PlannerConfig
from services.planner.plan_execution import PlanExecutor
from services.planner.plan_messages import execute_reply
from services.planner.planner_model import planner_push_model, push_model
from services.planner.planning_cell import PlanningCell
from services.planner.push_planner import PushPlanner
from services.planner.push_rollouts import Rollouts, directed_choice, roll_out
from services.planner.spread_margins import clearance_margins_m, one_sigma_reach_m, quantile_factor

LAB = load_lab_config()
CFG = LAB.services["planner"]
assert isinstance(CFG, PlannerConfig)


def _with_covariance(artifact: Path, out: Path, sigma_m: float, sigma_rad: float) -> Path:
    """The fixture model with one constant covariance for every push (the 'constant' uncertainty kind)."""
    art = ma.load_artifact(artifact)
    cov = np.diag([sigma_m**2, sigma_m**2, sigma_rad**2])
    u = UncertaintySpec(kind="constant", noise_covariance=tuple(tuple(float(v) for v in r) for r in cov))
    m = art.manifest.model_copy(update={"uncertainty": u, "model_id": f"{art.manifest.model_id}-c{sigma_m:g}"})
    return ma.write_artifact(out / m.model_id, m, art.weights)


def test_quantile_factor_is_the_one_sided_quantile_gaussian_or_student_t():
    assert quantile_factor(0.95, None) == pytest.approx(1.6449, abs=1e-4)
    nu = 5.0
    assert quantile_factor(0.95, nu) == pytest.approx(stats.t.ppf(0.95, nu) * math.sqrt((nu - 2) / nu))
    for bad in (0.4, 1.0, float("nan")):
        with pytest.raises(ValueError, match="confidence"):
            quantile_factor(bad, None)


def test_one_sigma_reach_is_the_worst_direction_plus_the_corners_swing():
    hd = 0.1
    cov = np.diag([4e-6, 1e-6, 1e-4])[None]
    assert one_sigma_reach_m(cov, hd)[0] == pytest.approx(0.002 + hd * 0.01)
    c, s = math.cos(0.7), math.sin(0.7)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rotated = (r @ cov[0] @ r.T)[None]
    assert one_sigma_reach_m(rotated, hd)[0] == pytest.approx(one_sigma_reach_m(cov, hd)[0])
    bad = np.array([cov[0], np.full((3, 3), np.nan), np.diag([np.inf, 0, 0])])
    reach = one_sigma_reach_m(bad, hd)
    assert np.isfinite(reach[0]) and np.isinf(reach[1:]).all()
    assert clearance_margins_m(cov, hd, 2.0)[0] == pytest.approx(2 * reach[0])
    with pytest.raises(ValueError, match=r"\(n, 3, 3\)"):
        one_sigma_reach_m(np.zeros((2, 3)), hd)


def _wall_cell(clearance_m: float) -> PlanningCell:
    wall = ObstaclePolygon(vertices_m=((0.2, -0.3), (0.25, -0.3), (0.25, 0.3), (0.2, 0.3)))
    cfg = CFG.model_copy(update={"clearance_m": clearance_m})
    return PlanningCell.for_lab(LAB, cfg, LAB.cell.model_copy(update={"obstacles": (wall,)}))


def test_margins_grow_the_obstacle_clearance_of_each_pose_and_nan_is_never_valid():
    cell = _wall_cell(0.01)
    half = LAB.cell.box.footprint.length_m / 2
    pose = np.array([[0.2 - half - 0.02, 0.0, 0.0]])  # its face 2 cm from the wall
    assert cell.valid_poses(pose)[0]
    assert cell.valid_poses(pose, np.array([0.005]))[0]
    assert not cell.valid_poses(pose, np.array([0.015]))[0]
    assert not cell.valid_poses(pose, np.array([np.inf]))[0]
    assert cell.pose_slack_m(pose, np.array([0.005]))[0] == pytest.approx(0.005, abs=1e-9)


def test_a_spread_aware_model_refuses_rollouts_its_spread_would_bring_to_the_wall(planner_artifact, tmp_path):
    sure = planner_push_model(PushPredictor.load(planner_artifact), LAB, CFG)
    assert not sure.spread_aware and not sure.margins_m(np.zeros((3, 3))).any()  # a point model: as before
    unsure = planner_push_model(PushPredictor.load(_with_covariance(planner_artifact, tmp_path, 0.004, 0.02)), LAB, CFG)
    z = quantile_factor(CFG.spread_confidence_ratio, None)
    assert unsure.spread_aware and unsure.spread_factor == pytest.approx(z)
    cell = _wall_cell(0.005)
    half = LAB.cell.box.footprint.length_m / 2
    start = np.array([0.2 - half - 0.05, 0.0, 0.0])  # 5 cm from the wall, pushed towards it
    controls = np.random.default_rng(0).uniform(size=(200, 3))
    plain, aware = roll_out(sure, cell, start, controls, 5), roll_out(unsure, cell, start, controls, 5)
    assert (aware.valid_steps <= plain.valid_steps).all()
    assert (aware.valid_steps < plain.valid_steps).sum() > 10  # pushes the spread makes too near
    margin = float(unsure.margins_m(controls[:1])[0])
    assert margin == pytest.approx(z * (0.004 + unsure.half_diagonal_m * 0.02))
    assert unsure.margin_one(tuple(controls[0])) == pytest.approx(margin)
    # every kept pose of the spread-aware rollouts is clear by clearance + margin
    for k in range(len(controls)):
        poses = aware.poses[k, 1 : aware.valid_steps[k] + 1]
        assert cell.valid_poses(poses, np.full(len(poses), margin)).all()


def test_a_spread_aware_plan_keeps_the_grown_clearance(planner_artifact, tmp_path):
    unsure = planner_push_model(PushPredictor.load(_with_covariance(planner_artifact, tmp_path, 0.004, 0.02)), LAB, CFG)
    cell = _wall_cell(0.005)
    half = LAB.cell.box.footprint.length_m / 2
    planner = PushPlanner(unsure, cell, CFG.model_copy(update={"clearance_m": 0.005}), seed=4)
    path = planner.plan((0.2 - half - 0.08, -0.15, 0.0), (0.2 - half - 0.08, 0.15, 0.0), time_limit_s=5.0)
    assert path.pushes_count
    margins = unsure.margins_m(path.controls)
    assert cell.valid_poses(path.poses[1:], margins).all()
    assert planner.still_valid(path)


def test_of_equal_progress_the_directed_choice_takes_the_surer_push():
    poses = np.zeros((2, 2, 3))
    poses[:, 1] = [0.01, 0.0, 0.0]  # both end at the same place
    rollouts = Rollouts(np.array([[0.1, 0.5, 0.5], [0.6, 0.5, 0.5]]), poses, np.array([1, 1]), np.array([0.01, 0.002]))
    target = np.array([0.1, 0.0, 0.0])
    ones = np.ones(2, dtype=np.int64)
    assert directed_choice(rollouts, ones, target, 0.5, spread_weight=1.0).control[0] == pytest.approx(0.6)
    poses[1, 1] = [0.005, 0.0, 0.0]  # the surer one makes 5 mm less progress: more than its 8 mm less spread?
    assert directed_choice(rollouts, ones, target, 0.5, spread_weight=1.0).control[0] == pytest.approx(0.6)
    poses[1, 1] = [-0.01, 0.0, 0.0]  # 2 cm less progress: the spread no longer decides
    assert directed_choice(rollouts, ones, target, 0.5, spread_weight=1.0).control[0] == pytest.approx(0.1)
    poses[1, 1] = [0.01, 0.0, 0.0]
    assert directed_choice(rollouts, ones, target, 0.5).control[0] == pytest.approx(0.1)  # no weight: the first


class _ModelCell:
    """The box moves exactly as the current model predicts."""

    def __init__(self, executor_model, start):  # type: ignore[no-untyped-def]
        self.model, self.pose = executor_model, np.array(start)

    def localize(self):  # type: ignore[no-untyped-def]
        from protocols.messages import SE2Pose

        return SE2Pose.of(*self.pose)

    def push(self, object_pose, push):  # type: ignore[no-untyped-def]
        from protocols.se2 import compose_arrays

        row = np.array([[push.approach_x_m, push.approach_y_m, push.approach_normal_rad, push.push_angle_rad,
                         push.distance_m]])  # fmt: skip
        self.pose = compose_arrays(self.pose, self.model.predictor.predict(row)[0])


def test_an_execution_takes_up_a_new_model_version_between_plans_never_during_one(planner_artifact, tmp_path):
    first = push_model(LAB, planner_artifact)
    second = push_model(LAB, _with_covariance(planner_artifact, tmp_path, 0.001, 0.005))
    cell = PlanningCell.for_lab(LAB, CFG)
    cfg = CFG.model_copy(update={"reuse_plans": False})
    link = _ModelCell(first, (-0.1, 0.0, 0.0))
    announced = [first]
    plans_seen = []

    def progress(state, record, message):  # type: ignore[no-untyped-def]
        if state == "pushing" and len(record.plans) not in plans_seen:
            plans_seen.append(len(record.plans))
            if len(record.plans) == 2:
                announced[0] = second  # announced while the second plan is followed

    executor = PlanExecutor(PushPlanner(first, cell, cfg, seed=2), link, cfg, progress, lambda: announced[0])
    record = executor.run("mpc", (0.1, 0.05, 0.0))
    ids = [p.model_id for p in record.plans]
    assert record.reached, record.reason
    assert record.model_switches_count == 1
    k = ids.index(second.predictor.model_id)
    assert k >= 2 and set(ids[:k]) == {first.predictor.model_id} and set(ids[k:]) == {second.predictor.model_id}


def test_an_executor_plans_at_the_fallback_confidence_only_when_none_keeps_the_configured_one(
    planner_artifact, tmp_path, monkeypatch
):
    """The first plan's passage is too narrow for the 0.99 margin (its solves are refused there): that plan is
    made at 0.95 and said so; a later plan (if the execution needs one) is tried at 0.99 first again. Without a
    fallback the execution stops where no plan keeps the configured confidence."""
    import dataclasses

    cfg = CFG.model_copy(update={"reuse_plans": False, "spread_confidence_ratio": 0.99,
                                 "spread_fallback_confidence_ratio": 0.95})  # fmt: skip
    model = planner_push_model(PushPredictor.load(_with_covariance(planner_artifact, tmp_path, 0.001, 0.005)), LAB, cfg)
    high, low = quantile_factor(0.99, None), quantile_factor(0.95, None)
    assert model.spread_factor == pytest.approx(high)
    solved_at: list[float] = []
    narrow = [True]  # the first plan's passage
    real_plan = PushPlanner.plan

    def plan(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        solved_at.append(self.model.spread_factor)
        path = real_plan(self, *args, **kwargs)
        if narrow[0] and self.model.spread_factor == high:
            return dataclasses.replace(path, controls=np.zeros((0, 3)), poses=path.poses[:1], exact=False)
        narrow[0] = False
        return path

    monkeypatch.setattr(PushPlanner, "plan", plan)
    said: list[str] = []
    cell = PlanningCell.for_lab(LAB, cfg)
    executor = PlanExecutor(PushPlanner(model, cell, cfg, seed=2), _ModelCell(model, (-0.1, 0.0, 0.0)), cfg,
                            lambda state, record, message: said.append(message))  # fmt: skip
    record = executor.run("multi_step", (0.1, 0.05, 0.0))
    assert record.reached, record.reason
    assert record.fallback_plans_count == 1 and record.model_switches_count == 0
    reply = execute_reply("execute-1", record, cfg.rotation_weight_m_per_rad)  # what the bus carries says it
    assert reply.fallback_plans_count == 1 and reply.model_switches_count == 0
    attempts = cfg.plan_attempts_count
    assert solved_at[: attempts + 1] == [high] * attempts + [low] and set(solved_at[attempts + 1 :]) <= {high}
    assert any("no plan keeps the clearance at 0.99: this one at 0.95" in m for m in said)

    narrow[0] = True
    strict = cfg.model_copy(update={"spread_fallback_confidence_ratio": 0.0})
    executor = PlanExecutor(PushPlanner(model, cell, strict, seed=2), _ModelCell(model, (-0.1, 0.0, 0.0)), strict)
    record = executor.run("multi_step", (0.1, 0.05, 0.0))
    assert not record.reached and record.reason == "no plan found from the pose now"
    assert record.fallback_plans_count == 0 and record.pushes_count == 0
