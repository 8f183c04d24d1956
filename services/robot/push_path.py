"""From a push in the object frame (thesis 3.1) to the table-frame waypoints of thesis 4.1.1, and from table to
robot base coordinates. Pure geometry, no I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocols.messages import PushSpec, SE2Pose
from protocols.messages.push import PUSH_ANGLE_LIMIT_RAD
from services.robot.config import RobotConfig

Point = tuple[float, float, float]
#: tool z pointing down at the table, as a UR rotation vector in a base frame whose z is the table's
TOOL_DOWN_ROTVEC = (0.0, math.pi, 0.0)


@dataclass(frozen=True)
class PushWaypoints:
    """Table-frame points of one push. The pusher centre is at `contact` when its surface touches A."""

    approach_point: tuple[float, float]
    direction_rad: float
    above_start: Point
    start: Point
    contact: Point
    target: Point
    retreat: Point


def push_waypoints(object_pose: SE2Pose, push: PushSpec, cfg: RobotConfig) -> PushWaypoints:
    c, s = math.cos(object_pose.yaw_rad), math.sin(object_pose.yaw_rad)
    ax = object_pose.x_m + c * push.approach_x_m - s * push.approach_y_m
    ay = object_pose.y_m + s * push.approach_x_m + c * push.approach_y_m
    normal = object_pose.yaw_rad + push.approach_normal_rad  # inward normal at A, table frame
    direction = normal + push.push_angle_rad
    nx, ny = math.cos(normal), math.sin(normal)
    vx, vy = math.cos(direction), math.sin(direction)
    cx, cy = ax - cfg.pusher_radius_m * nx, ay - cfg.pusher_radius_m * ny
    sx, sy = cx - cfg.setback_m * vx, cy - cfg.setback_m * vy
    tx, ty = cx + push.distance_m * vx, cy + push.distance_m * vy
    h = cfg.push_height_m
    return PushWaypoints(
        approach_point=(ax, ay),
        direction_rad=math.atan2(vy, vx),
        above_start=(sx, sy, cfg.transit_height_m),
        start=(sx, sy, h),
        contact=(cx, cy, h),
        target=(tx, ty, h),
        retreat=(sx, sy, cfg.retreat_height_m),
    )


def workspace_problems(wp: PushWaypoints, cfg: RobotConfig) -> list[str]:
    """Why these waypoints cannot be executed on this table (empty if they can)."""
    half_x = cfg.table_length_m / 2 - cfg.table_margin_m - cfg.pusher_radius_m
    half_y = cfg.table_width_m / 2 - cfg.table_margin_m - cfg.pusher_radius_m
    problems = []
    for name in ("start", "contact", "target"):
        x, y, _ = getattr(wp, name)
        if abs(x) > half_x or abs(y) > half_y:
            problems.append(
                f"{name} ({x:.3f}, {y:.3f}) m is outside the table's workspace (|x| <= {half_x:.3f}, "
                f"|y| <= {half_y:.3f})"
            )
    return problems


def table_to_base(point: Point, cfg: RobotConfig) -> list[float]:
    """A TCP pose (x, y, z, rx, ry, rz) in the robot base frame for a table-frame point, tool pointing down."""
    bx, by, bz = cfg.base_in_table_m
    dx, dy, dz = point[0] - bx, point[1] - by, point[2] - bz
    c, s = math.cos(cfg.base_yaw_in_table_rad), math.sin(cfg.base_yaw_in_table_rad)
    return [c * dx + s * dy, -s * dx + c * dy, dz, *TOOL_DOWN_ROTVEC]


def base_to_table(pose: list[float] | tuple[float, ...], cfg: RobotConfig) -> Point:
    bx, by, bz = cfg.base_in_table_m
    c, s = math.cos(cfg.base_yaw_in_table_rad), math.sin(cfg.base_yaw_in_table_rad)
    x, y, z = pose[0], pose[1], pose[2]
    return (bx + c * x - s * y, by + s * x + c * y, bz + z)


def progress_along(point: Point, start: Point, direction_rad: float) -> float:
    """How far `point` has travelled from `start` along the push direction (metres)."""
    return (point[0] - start[0]) * math.cos(direction_rad) + (point[1] - start[1]) * math.sin(direction_rad)


def border_point(u: float, length_m: float, width_m: float) -> tuple[float, float, float]:
    """A point on the border of a length x width rectangle (object frame, centred) for u in [0, 1), walking
    counter-clockwise from the middle of the -y side; returns (x, y, inward normal angle)."""
    perimeter = 2 * (length_m + width_m)
    s = (u % 1.0) * perimeter
    hl, hw = length_m / 2, width_m / 2
    edges = (  # start point, direction, inward normal: bottom (-y), right (+x), top (+y), left (-x)
        ((0.0, -hw), (1.0, 0.0), math.pi / 2, hl),
        ((hl, -hw), (0.0, 1.0), math.pi, width_m),
        ((hl, hw), (-1.0, 0.0), -math.pi / 2, length_m),
        ((-hl, hw), (0.0, -1.0), 0.0, width_m),
        ((-hl, -hw), (1.0, 0.0), math.pi / 2, hl),
    )
    for (x0, y0), (dx, dy), normal, edge in edges:
        if s <= edge:
            return x0 + dx * s, y0 + dy * s, normal
        s -= edge
    return 0.0, -hw, math.pi / 2


def random_push(
    rng: np.random.Generator, length_m: float, width_m: float, distance_m: float | tuple[float, float]
) -> PushSpec:
    """A push drawn as in thesis table 3.1: approach uniform on the border, angle U(-0.5, 0.5) rad, and a fixed
    distance or one drawn from U(min, max)."""
    u = float(rng.uniform())
    x, y, normal = border_point(u, length_m, width_m)
    d = float(rng.uniform(*distance_m)) if isinstance(distance_m, tuple) else float(distance_m)
    return PushSpec(
        border_param=u,
        approach_x_m=x,
        approach_y_m=y,
        approach_normal_rad=normal,
        push_angle_rad=float(rng.uniform(-PUSH_ANGLE_LIMIT_RAD, PUSH_ANGLE_LIMIT_RAD)),
        distance_m=d,
    )
