"""Coverage of the table by the exploration's start poses, and the push choice that steers by it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_config import DEFAULT_CONFIG, load_lab_config
from protocols.messages import SE2Pose
from protocols.push_geometry import thesis_inputs
from protocols.se2 import compose_arrays
from services.explorer.coverage import Coverage
from services.explorer.push_choice import choose, coverage_choice, predicted_ends
from services.explorer.push_sampler import draw_push

CELL = load_lab_config(DEFAULT_CONFIG).cell


def _coverage() -> Coverage:
    return Coverage(cell_m=0.05, inner_radius_m=0.12, yaw_period_rad=math.pi, yaw_bins=6)


def test_the_inner_cells_are_those_whose_centre_lies_inside_the_inner_zone() -> None:
    cells = _coverage().inner_cells()
    assert len(cells) == 16  # centres at +-0.025 and +-0.075 m: the farthest at 0.106 m < 0.12 m
    assert (1, 1) in cells and (-2, -2) in cells and (2, 0) not in cells  # (0.125, 0.025) lies outside


def test_counts_fold_yaw_by_the_boxs_symmetry_and_name_the_emptiest_cell() -> None:
    cov = _coverage().add_all([SE2Pose.of(0.01, 0.01, 0.1), SE2Pose.of(0.01, 0.01, 0.1 + math.pi)] * 8)
    assert cov.yaw_counts[0] == 16  # a rectangle turned half round is the same rectangle
    s = cov.summary()
    assert (s.pushes, s.inner_cells, s.empty_cells, s.min_cell_share) == (16, 16, 15, 0.0)
    assert s.min_yaw_bin_ratio == 0.0
    assert "15 empty" in s.text()


def test_scarcity_is_lower_where_fewer_pushes_started() -> None:
    cov = _coverage().add_all([SE2Pose.of(0.01, 0.01, 0.1)] * 10)
    assert cov.scarcity(SE2Pose.of(-0.06, -0.06, 1.2)) < cov.scarcity(SE2Pose.of(0.02, 0.02, 0.1))
    outside = cov.scarcity(SE2Pose.of(0.16, 0.0, 1.2))  # the safety ring: allowed, not sought
    assert outside > cov.scarcity(SE2Pose.of(0.06, 0.0, 1.2))


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_start_pose_with_nan_or_inf_is_refused_by_name(bad: float) -> None:
    with pytest.raises(ValueError, match="NaN or infinity"):
        _coverage().add(SE2Pose.model_construct(x_m=bad, y_m=0.0, yaw_rad=0.0))


def test_the_choice_is_the_scarcest_at_zero_temperature_and_refuses_bad_scores() -> None:
    rng = np.random.default_rng(0)
    assert choose(rng, np.array([3.0, 1.0, 2.0]), 0.0) == 1
    picks = {choose(rng, np.array([1.0, 1.0, 9.0]), 0.0) for _ in range(50)}
    assert picks == {0, 1}  # ties are broken at random
    with pytest.raises(ValueError, match="finite"):
        choose(rng, np.array([1.0, math.nan]), 0.5)
    with pytest.raises(ValueError, match="no candidate"):
        choose(rng, np.array([]), 0.5)


def test_the_predicted_end_moves_the_box_the_way_a_centred_push_heads() -> None:
    fp = CELL.box.footprint
    rng = np.random.default_rng(3)
    start = SE2Pose.of(0.0, 0.0, 0.0)
    pushes = [draw_push(rng, fp, 2, CELL.zones, start, 100).push for _ in range(20)]  # type: ignore[union-attr]
    ends = predicted_ends(start, pushes, fp)
    for push, end in zip(pushes, ends, strict=True):
        heading = push.approach_normal_rad + push.push_angle_rad
        assert np.hypot(end[0], end[1]) <= push.distance_m + 1e-9
        if np.hypot(end[0], end[1]) > 0.005:
            assert math.cos(math.atan2(end[1], end[0]) - heading) > 0  # forward, not back


def _world_move(push: np.ndarray) -> np.ndarray:
    """The test's world, not the choice's model: the box slides 80 % of the push along its line and turns by the
    line's lever about the centre, with a drift of its own."""
    x_a, y_a, alpha, beta, d = push
    heading = alpha + beta
    lever = x_a * np.sin(heading) - y_a * np.cos(heading)
    return np.array([0.8 * d * np.cos(heading) + 0.003, 0.8 * d * np.sin(heading) - 0.001, 40.0 * lever * d + 0.01])


def _explore(steer: bool, seed: int, pushes: int = 600) -> Coverage:
    """A box pushed by the protocol's pushes on a world unlike the choice's guess (another c and friction, a
    drift and noise): the choice must steer by coverage, not by knowing the world."""
    fp, zones = CELL.box.footprint, CELL.zones
    rng = np.random.default_rng(seed)
    cov, pose = _coverage(), SE2Pose.of(0.0, 0.0, 0.0)
    while cov.total < pushes:
        drawn = [draw_push(rng, fp, 2, zones, pose, 10_000) for _ in range(16 if steer else 1)]
        candidates = [z.push for z in drawn if z is not None]
        if not candidates:
            pose = SE2Pose.of(0.0, 0.0, 0.0)
            continue
        i = coverage_choice(rng, pose, candidates, fp, cov, 0.02) if steer else 0
        cov.add(pose)
        move = _world_move(thesis_inputs([candidates[i]])[0]) + rng.normal(0.0, [0.003, 0.003, 0.03])
        pose = SE2Pose.of(*compose_arrays(pose.as_tuple(), move))
    return cov


def test_steering_by_coverage_spreads_the_starts_where_a_random_walk_does_not() -> None:
    random_walk = [_explore(False, seed).summary() for seed in (1, 2)]
    steered = [_explore(True, seed).summary() for seed in (1, 2)]
    assert all(s.min_cell_share >= 0.02 and s.min_yaw_bin_ratio >= 0.5 for s in steered), steered
    assert min(s.min_cell_share for s in steered) > max(s.min_cell_share for s in random_walk)


def test_the_random_strategy_is_the_protocols_draw_and_coverage_one_of_its_draws() -> None:
    from services.explorer.config import ExplorerConfig
    from services.explorer.push_choice import coverage_of, next_push

    pose = SE2Pose.of(0.02, -0.03, 0.4)
    random_cfg = ExplorerConfig(strategy="random")
    plain = draw_push(np.random.default_rng(7), CELL.box.footprint, 2, CELL.zones, pose, 10_000)
    assert next_push(np.random.default_rng(7), random_cfg, CELL, pose, coverage_of(random_cfg, CELL)) == plain
    cfg = ExplorerConfig(strategy="coverage", candidates_count=8)
    rng = np.random.default_rng(7)
    drawn = [draw_push(rng, CELL.box.footprint, 2, CELL.zones, pose, 10_000) for _ in range(8)]
    chosen = next_push(np.random.default_rng(7), cfg, CELL, pose, coverage_of(cfg, CELL))
    assert chosen is not None and chosen.push in [d.push for d in drawn if d is not None]
    assert next_push(rng, cfg, CELL, SE2Pose.of(0.5, 0.0, 0.0), coverage_of(cfg, CELL)) is None  # emergency zone


def test_yaw_bins_must_divide_half_a_turn() -> None:
    from pydantic import ValidationError

    from services.explorer.config import ExplorerConfig

    with pytest.raises(ValidationError, match="whole bins"):
        ExplorerConfig(coverage_yaw_bin_deg=35.0)


def test_where_the_model_is_unsure_weighs_for_a_draw_and_bad_spreads_are_refused() -> None:
    fp = CELL.box.footprint
    rng = np.random.default_rng(5)
    start = SE2Pose.of(0.0, 0.0, 0.0)
    pushes = [draw_push(rng, fp, 2, CELL.zones, start, 100).push for _ in range(6)]  # type: ignore[union-attr]
    cov = _coverage()
    spreads = np.array([0.001, 0.001, 0.05, 0.001, 0.001, 0.001])
    assert coverage_choice(rng, start, pushes, fp, cov, 0.0, spreads, uncertainty_weight=100.0) == 2
    with pytest.raises(ValueError, match="finite"):
        coverage_choice(rng, start, pushes, fp, cov, 0.0, np.array([0.01, math.nan, 0, 0, 0, 0]), 1.0)
    with pytest.raises(ValueError, match="6 finite"):
        coverage_choice(rng, start, pushes, fp, cov, 0.0, np.array([0.01]), 1.0)
