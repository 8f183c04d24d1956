"""The planner's geometry: box poses on the table and clear of obstacles (NaN never valid), pushes whose pusher
path would cross an obstacle or leave the workspace refused, the control map's ranges (thesis 3.4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_config import load_lab_config
from lab_config.cell import ObstacleConfig
from protocols.push_geometry import Footprint
from services.planner.config import PlannerConfig
from services.planner.planning_cell import ConvexObstacle, PlanningCell
from services.planner.push_controls import ControlMap, chained_controls, random_controls

LAB = load_lab_config()
WALL = ObstacleConfig.rectangle(0.0, -0.12, 0.06, 0.2)  # x -0.03..0.03, y -0.22..-0.02


def _cell(clearance_m: float = 0.015) -> PlanningCell:
    cfg = PlannerConfig(clearance_m=clearance_m)
    return PlanningCell.for_lab(LAB, cfg, LAB.cell.model_copy(update={"obstacles": (WALL,)}))


def test_box_poses_on_the_table_and_clear_of_the_wall():
    cell = _cell()
    half_width = LAB.cell.box.width_m / 2
    poses = np.array([
        (-0.22, -0.06, 0.0),  # left of the wall
        (0.0, 0.2, 0.0),  # above its end: 0.2 - 0.081 - (-0.02) = 0.099 m clear
        (0.0, -0.02 + half_width + 0.01, 0.0),  # 1 cm above the wall's end: inside the 1.5 cm clearance
        (0.0, -0.1, 0.0),  # on it
        (0.44, 0.0, 0.0),  # off the table's +x edge
        (0.3, 0.0, math.pi / 2),  # turned: corners still on the table
        (np.nan, 0.0, 0.0),
        (0.0, np.inf, 0.0),
    ])  # fmt: skip
    assert cell.valid_poses(poses).tolist() == [True, True, False, False, False, True, False, False]


def test_clearance_is_a_margin_the_box_keeps():
    tight, loose = _cell(0.0), _cell(0.03)
    just_above = np.array([(0.0, -0.02 + LAB.cell.box.width_m / 2 + 0.02, 0.0)])
    assert tight.valid_poses(just_above)[0] and not loose.valid_poses(just_above)[0]


def test_point_clearance_of_a_convex_obstacle():
    square = ConvexObstacle(np.array([(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]))  # clockwise: reordered
    d = square.point_clearance(np.array([(0.0, 0.0), (2.0, 0.0), (0.0, -3.0)]))
    assert d.tolist() == pytest.approx([-1.0, 1.0, 2.0])


def test_a_push_whose_pusher_path_crosses_the_wall_is_refused():
    cell = _cell()
    controls = ControlMap(LAB.cell.box.footprint)
    # the box just right of the wall; a push from its -x side (border 0.75: the middle of -x) starts in the wall
    pose = np.array([[0.03 + LAB.cell.box.length_m / 2 + 0.005, -0.12, 0.0]])
    from_left = controls.pushes(np.array([[0.75, 0.5, 0.5]]))
    from_right = controls.pushes(np.array([[0.25, 0.5, 0.5]]))
    assert not cell.clear_pushes(pose, from_left)[0]
    assert cell.clear_pushes(pose, from_right)[0]


def test_controls_map_to_the_thesis_ranges():
    footprint = Footprint(0.23, 0.162)
    m = ControlMap(footprint)
    rng = np.random.default_rng(0)
    x = m.pushes(random_controls(rng, 2000))
    assert x[:, 3].min() >= -0.5 and x[:, 3].max() <= 0.5 and x[:, 3].std() > 0.2
    assert x[:, 4].min() >= 0.01 and x[:, 4].max() <= 0.03
    scalar = np.array([footprint.border_point(u) for u in np.linspace(0, 0.999, 101)])
    assert np.allclose(footprint.border_points(np.linspace(0, 0.999, 101)), scalar)
    spec = m.push_spec(np.array([0.75, 1.0, 0.0]))
    assert spec.push_angle_rad == pytest.approx(0.5) and spec.distance_m == pytest.approx(0.01)
    with pytest.raises(ValueError, match="finite"):
        m.pushes(np.array([[np.nan, 0.5, 0.5]]))


def test_chained_controls_stay_near_the_previous_approach_and_wrap():
    c = chained_controls(np.random.default_rng(1), 500, 0.99, 0.02)
    offset = (c[:, 0] - 0.99 + 0.5) % 1.0 - 0.5
    assert np.all((c[:, 0] >= 0) & (c[:, 0] < 1)) and np.abs(offset).max() < 0.1 and abs(offset.std() - 0.02) < 0.005
