"""Where the arm may rest so that it cannot hide the box's tag from the camera: pure geometry, no I/O.

The camera sees the tag along the sight lines from its nominal mounting ([cell.camera]) to the tag's corners and
centre (on the box top, at the pose the push started from, moved by the push). The arm above the pusher tip is
modelled as a vertical cylinder from the tip up past the wrist; a rest point is view-clear when that cylinder
stays `occluder_radius_m` away from every sight line. The upper arm and forearm come from the base, behind the
table as the camera sees it, and are not modelled."""

from __future__ import annotations

import math

import numpy as np

from lab_config.cell import CellConfig
from protocols.messages import SE2Pose
from services.robot.config import RobotConfig

Point = tuple[float, float, float]
#: view-clear rest points tried (each needs the controller's inverse kinematics) before the park point
MAX_REST_CANDIDATES = 4


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Shortest distance between the segments p0-p1 and q0-q1 (3-D)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    if a < 1e-12 and e < 1e-12:
        return float(np.linalg.norm(r))
    if a < 1e-12:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = float(d1 @ r)
        if e < 1e-12:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = float(d1 @ d2)
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = min(max(-c / a, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    return float(np.linalg.norm((p0 + d1 * s) - (q0 + d2 * t)))


def tag_sight_lines(cell: CellConfig, box: SE2Pose) -> list[tuple[np.ndarray, np.ndarray]]:
    """Segments from the camera to the box tag's four corners and its centre."""
    camera = np.array(cell.camera.position_m, dtype=float)
    h = cell.tags.box_tag_size_m / 2
    z = cell.box_tag_height_m
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    points = [(0.0, 0.0), (-h, -h), (h, -h), (h, h), (-h, h)]
    return [(camera, np.array([box.x_m + c * x - s * y, box.y_m + s * x + c * y, z])) for x, y in points]


def hides_tag(tip: Point, cell: CellConfig, box: SE2Pose, occluder_radius_m: float, occluder_height_m: float) -> bool:
    """True if an arm resting with its pusher tip at `tip` comes within `occluder_radius_m` of a sight line."""
    bottom = np.array(tip, dtype=float)
    top = bottom + np.array([0.0, 0.0, occluder_height_m])
    return any(segment_distance(bottom, top, a, b) < occluder_radius_m for a, b in tag_sight_lines(cell, box))


def view_clear_points(
    preferred: Point,
    boxes: list[SE2Pose],
    cell: CellConfig,
    occluder_radius_m: float,
    occluder_height_m: float,
    reach_radii_m: tuple[float, ...],
    half_extent_m: tuple[float, float],
) -> list[Point]:
    """Rest points from which the arm cannot hide the tag of the box at any of `boxes` (where it was, where it
    may be now), nearest to `preferred` first: `preferred` alone if it is clear, else points at its height on
    circles of `reach_radii_m` around the last box pose, every 15 deg, within `half_extent_m` of the table
    centre. Empty if there is none (a cell whose camera sees the box through the whole workspace)."""

    def hides(p: Point) -> bool:
        return any(hides_tag(p, cell, b, occluder_radius_m, occluder_height_m) for b in boxes)

    if not hides(preferred):
        return [preferred]
    box = boxes[-1]
    found = []
    for radius in reach_radii_m:
        for k in range(24):
            a = k * math.pi / 12
            p = (box.x_m + radius * math.cos(a), box.y_m + radius * math.sin(a), preferred[2])
            if abs(p[0]) <= half_extent_m[0] and abs(p[1]) <= half_extent_m[1] and not hides(p):
                found.append(p)
    return sorted(found, key=lambda p: math.dist(p, preferred))


def rest_points_after_push(
    retreat: Point, start: SE2Pose, direction_rad: float, distance_m: float, cell: CellConfig, cfg: RobotConfig
) -> list[Point]:
    """`view_clear_points` for a push that ended above Start: the box judged where it was and where the push may
    have moved it (its pose shifted by the push distance along the push), within the robot's table margin."""
    moved = SE2Pose(
        x_m=start.x_m + math.cos(direction_rad) * distance_m,
        y_m=start.y_m + math.sin(direction_rad) * distance_m,
        yaw_rad=start.yaw_rad,
    )
    half = (cell.table.length_m / 2 - cfg.table_margin_m, cell.table.width_m / 2 - cfg.table_margin_m)
    return view_clear_points(
        retreat, [start, moved], cell, cfg.occluder_radius_m, cfg.occluder_height_m, cfg.view_clear_radii_m, half
    )


def rest_choices(
    retreat: Point, start: SE2Pose, direction_rad: float, distance_m: float, cell: CellConfig, cfg: RobotConfig
) -> list[Point]:
    """Where the arm goes after a push, in the order the robot tries them (the first its controller has inverse
    kinematics for): none when the retreat point above Start is itself clear of the camera's view; else the
    first MAX_REST_CANDIDATES view-clear points, then the park point. The robot service and the in-process cell
    both follow it, so a bench measures the robot the lab runs."""
    candidates = rest_points_after_push(retreat, start, direction_rad, distance_m, cell, cfg)
    if candidates[:1] == [retreat]:
        return []
    return [*candidates[:MAX_REST_CANDIDATES], cfg.park_point_m]
