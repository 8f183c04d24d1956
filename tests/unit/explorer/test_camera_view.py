"""Where the arm may rest after a push: segment distances, and a rest point the camera can see the tag past."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config.cell import CellConfig
from protocols.messages import SE2Pose
from services.robot.camera_view import hides_tag, segment_distance, view_clear_points
from services.robot.config import RobotConfig

CELL, CFG = CellConfig(), RobotConfig()


@pytest.mark.parametrize(
    ("p0", "p1", "q0", "q1", "expected"),
    [
        ((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), 1.0),  # parallel
        ((0, 0, 0), (1, 0, 0), (0.5, -1, 1), (0.5, 1, 1), 1.0),  # crossing above
        ((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), 1.0),  # collinear, apart
        ((0, 0, 0), (0, 0, 0), (1, 1, 0), (1, 1, 0), 2**0.5),  # two points
    ],
)
def test_segment_distance(p0, p1, q0, q1, expected):
    args = [np.array(v, dtype=float) for v in (p0, p1, q0, q1)]
    assert segment_distance(*args) == pytest.approx(expected)


def test_an_arm_between_camera_and_box_hides_the_tag_and_a_clear_point_is_found():
    box = SE2Pose.of(0.0, 0.0, 0.3)
    camera = np.array(CELL.camera.position_m)
    tag = np.array([0.0, 0.0, CELL.box_tag_height_m])
    on_the_line = tuple(camera + 0.8 * (tag - camera))  # on the sight line, near the box
    assert hides_tag(on_the_line, CELL, box, CFG.occluder_radius_m, CFG.occluder_height_m)
    rests = view_clear_points(
        on_the_line, [box], CELL, CFG.occluder_radius_m, CFG.occluder_height_m, CFG.view_clear_radii_m, (0.43, 0.33)
    )
    rest = rests[0]
    assert rest[2] == on_the_line[2]
    assert not hides_tag(rest, CELL, box, CFG.occluder_radius_m, CFG.occluder_height_m)
    behind = (0.0, 0.2, 0.25)  # beyond the box as the camera sees it: already clear, kept
    assert view_clear_points(behind, [box], CELL, 0.05, 0.45, (0.22,), (0.43, 0.33)) == [behind]


def test_a_camera_that_sees_nothing_past_any_rest_point_gives_none():
    box = SE2Pose.of(0.0, 0.0, 0.0)
    assert view_clear_points((0.0, -0.1, 0.25), [box], CELL, 5.0, 0.45, (0.22,), (0.43, 0.33)) == []
