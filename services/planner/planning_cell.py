"""What the planner must keep the box and the pusher out of: the table edge and the obstacles, with margins.
Box poses are checked many at a time (a directed sampling call asks for 100): separating axes between the box
rectangle and each convex obstacle, the table edge against the box corners. A push is also checked: the pusher
goes down at Start and travels to the target at push height, lower than any obstacle, so its path must clear
them by its radius. Every check errs on the safe side (a separating-axis gap is never larger than the true
distance). Pure numpy, no I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from lab_config.cell import CellConfig
from lab_config.schema import LabConfig
from protocols.messages import ObstaclePolygon
from protocols.push_geometry import ROBOT_SETBACK_M, ROBOT_TABLE_MARGIN_M, Footprint
from protocols.se2 import wrap_angle
from services.planner.config import PlannerConfig

Vec = NDArray[np.float64]
Mask = NDArray[np.bool_]


@dataclass(frozen=True)
class ConvexObstacle:
    vertices: Vec  # (m, 2), counter-clockwise
    normals: Vec = field(init=False)  # (m, 2) outward unit normals of the edges
    offsets: Vec = field(init=False)  # (m,) normal . p <= offset inside

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.isfinite(v).all():
            raise ValueError("an obstacle needs at least 3 finite (x, y) vertices")
        area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if area < 0:
            v = v[::-1]
        edges = np.roll(v, -1, axis=0) - v
        n = np.column_stack([edges[:, 1], -edges[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "offsets", np.einsum("ij,ij->i", n, v))

    def point_clearance(self, points: Vec) -> Vec:
        """A lower bound of each point's distance outside the polygon (negative inside): its largest edge
        distance (exact along edges, smaller than the true distance near a vertex)."""
        return np.max(points @ self.normals.T - self.offsets, axis=-1)


@dataclass(frozen=True)
class PlanningCell:
    footprint: Footprint
    table_half_m: tuple[float, float]
    obstacles: tuple[ConvexObstacle, ...]
    clearance_m: float
    table_margin_m: float
    pusher_radius_m: float
    pusher_workspace_half_m: tuple[float, float]
    setback_m: float
    base_xy_m: tuple[float, float] = (0.0, 0.0)
    reach_m: float = float("inf")
    bounds_m: tuple[float, float, float, float] = field(init=False)  # x min, x max, y min, y max of the centre

    def __post_init__(self) -> None:
        inner = min(self.footprint.length_m, self.footprint.width_m) / 2 + self.table_margin_m
        hx, hy = self.table_half_m
        if hx <= inner or hy <= inner:
            raise ValueError(f"a {self.footprint.length_m} x {self.footprint.width_m} m box does not fit the table")
        object.__setattr__(self, "bounds_m", (-hx + inner, hx - inner, -hy + inner, hy - inner))

    @classmethod
    def of(
        cls,
        cell: CellConfig,
        *,
        clearance_m: float,
        table_margin_m: float,
        robot_table_margin_m: float,
        setback_m: float,
        obstacles: tuple[ObstaclePolygon, ...] | None = None,
        reach_m: float = float("inf"),
    ) -> PlanningCell:
        """The cell's table and obstacles (or the given ones), the box footprint and the pusher's workspace
        (the robot keeps its tip `robot_table_margin_m` inside the table edge)."""
        polygons = [o.vertices_m for o in cell.obstacles] if obstacles is None else [o.vertices_m for o in obstacles]
        hx, hy = cell.table.length_m / 2, cell.table.width_m / 2
        r = cell.robot.pusher_radius_m
        return cls(
            footprint=cell.box.footprint,
            table_half_m=(hx, hy),
            obstacles=tuple(ConvexObstacle(np.array(p, dtype=float)) for p in polygons),
            clearance_m=clearance_m,
            table_margin_m=table_margin_m,
            pusher_radius_m=r,
            pusher_workspace_half_m=(hx - robot_table_margin_m - r, hy - robot_table_margin_m - r),
            setback_m=setback_m,
            base_xy_m=(cell.robot.base_x_m, cell.robot.base_y_m),
            reach_m=reach_m,
        )

    @classmethod
    def for_lab(
        cls,
        lab: LabConfig,
        planner: PlannerConfig,
        cell: CellConfig | None = None,
        obstacles: tuple[ObstaclePolygon, ...] | None = None,
    ) -> PlanningCell:
        """The lab's cell (or `cell`) as the planner sees it, with the robot's table margin and setback."""
        robot = lab.services.get("robot")  # the robot service's block, read by its field names
        return cls.of(
            cell or lab.cell,
            clearance_m=planner.clearance_m,
            table_margin_m=planner.table_margin_m,
            robot_table_margin_m=float(getattr(robot, "table_margin_m", ROBOT_TABLE_MARGIN_M)),
            setback_m=float(getattr(robot, "setback_m", ROBOT_SETBACK_M)),
            obstacles=obstacles,
            reach_m=planner.arm_reach_m,
        )

    def obstacle_polygons(self) -> tuple[ObstaclePolygon, ...]:
        return tuple(
            ObstaclePolygon(vertices_m=tuple((float(x), float(y)) for x, y in o.vertices)) for o in self.obstacles
        )

    # --- box poses ---------------------------------------------------------------------------------------------
    def corners(self, poses: Vec) -> Vec:
        """(n, 4, 2) box corners for (n, 3) poses."""
        hl, hw = self.footprint.length_m / 2, self.footprint.width_m / 2
        local = np.array([(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)])
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        x = poses[:, 0, None] + c[:, None] * local[:, 0] - s[:, None] * local[:, 1]
        y = poses[:, 1, None] + s[:, None] * local[:, 0] + c[:, None] * local[:, 1]
        return np.stack([x, y], axis=-1)

    def valid_poses(self, poses: Vec, margins_m: Vec | None = None) -> Mask:
        """Which (n, 3) box poses are on the table (`table_margin_m` inside the edge) and `clearance_m` clear of
        every obstacle, plus each pose's margin where given (the chance constraint of a push's predicted spread,
        `spread_margins.py`). NaN or infinite poses are never valid."""
        return self.pose_slack_m(poses, margins_m) >= 0.0

    def pose_slack_m(self, poses: Vec, margins_m: Vec | None = None) -> Vec:
        """How far each (n, 3) pose is from being invalid: the least of the table-edge room (beyond the margin)
        and the obstacle gaps (beyond the clearance and `margins_m`); negative when invalid, -inf for NaN. What
        a box too near an obstacle is pushed to increase."""
        p = np.atleast_2d(np.asarray(poses, dtype=float))
        finite = np.isfinite(p).all(axis=1)
        p = np.where(finite[:, None], p, 0.0)
        corners = self.corners(p)
        hx, hy = self.table_half_m
        m = self.table_margin_m
        slack = np.minimum(
            (hx - m - np.abs(corners[..., 0])).min(axis=1), (hy - m - np.abs(corners[..., 1])).min(axis=1)
        )
        extra = 0.0 if margins_m is None else np.broadcast_to(np.asarray(margins_m, dtype=float), (len(p),))
        for obstacle in self.obstacles:
            slack = np.minimum(slack, self._gap(corners, p[:, 2], obstacle) - self.clearance_m - extra)
        return np.where(finite, slack, -np.inf)

    def _gap(self, corners: Vec, yaw: Vec, obstacle: ConvexObstacle) -> Vec:
        """Separating axes (the box's two and the obstacle's edge normals): a gap wider than the clearance along
        any of them keeps the box that far from the obstacle."""
        box_axes = np.stack(
            [np.column_stack([np.cos(yaw), np.sin(yaw)]), np.column_stack([-np.sin(yaw), np.cos(yaw)])], 1
        )
        gap = np.full(len(corners), -np.inf)
        # box axes: (n, 2 axes, 4 corners) and (n, 2 axes, m vertices)
        pb = np.einsum("nak,nck->nac", box_axes, corners)
        po = np.einsum("nak,mk->nam", box_axes, obstacle.vertices)
        g = np.maximum(po.min(axis=2) - pb.max(axis=2), pb.min(axis=2) - po.max(axis=2))
        gap = np.maximum(gap, g.max(axis=1))
        # obstacle normals: the obstacle spans up to its offset along its own outward normal
        pc = corners @ obstacle.normals.T  # (n, 4, m)
        g2 = pc.min(axis=1) - obstacle.offsets  # box beyond the edge line
        return np.maximum(gap, g2.max(axis=1))

    # --- pushes ------------------------------------------------------------------------------------------------
    def clear_pushes(self, poses: Vec, inputs: Vec) -> Mask:
        """Which pushes (thesis inputs, (n, 5)) from (n, 3) box poses the robot can make: Start, contact and
        target inside the pusher's workspace and within the arm's reach of its base, and every point of the
        pusher's path at push height clear of the obstacles by its radius plus the clearance."""
        p = np.atleast_2d(poses)
        x = np.atleast_2d(inputs)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        ax = p[:, 0] + c * x[:, 0] - s * x[:, 1]
        ay = p[:, 1] + s * x[:, 0] + c * x[:, 1]
        normal = p[:, 2] + x[:, 2]
        heading = normal + x[:, 3]
        r = self.pusher_radius_m
        cx, cy = ax - r * np.cos(normal), ay - r * np.sin(normal)
        hc, hs = np.cos(heading), np.sin(heading)
        travel = np.stack([-self.setback_m * np.ones(len(p)), np.zeros(len(p)), x[:, 4]], axis=1)  # (n, 3)
        px = cx[:, None] + travel * hc[:, None]
        py = cy[:, None] + travel * hs[:, None]
        wx, wy = self.pusher_workspace_half_m
        ok = (np.abs(px) <= wx).all(axis=1) & (np.abs(py) <= wy).all(axis=1)
        bx, by = self.base_xy_m
        ok &= (np.hypot(px - bx, py - by) <= self.reach_m).all(axis=1)
        if self.obstacles:
            # the path from Start to target, sampled every 5 mm (a 3 cm push: 10 points)
            steps = max(2, math.ceil((self.setback_m + float(np.max(x[:, 4]))) / 0.005) + 1)
            t = np.linspace(0.0, 1.0, steps)
            length = self.setback_m + x[:, 4]
            along = -self.setback_m + t[None, :] * length[:, None]
            pts = np.stack([cx[:, None] + along * hc[:, None], cy[:, None] + along * hs[:, None]], axis=-1)
            for obstacle in self.obstacles:
                ok &= (obstacle.point_clearance(pts) > r + self.clearance_m).all(axis=1)
        return ok


def se2_distances(poses: Vec, goal: Vec | tuple[float, float, float], rotation_weight: float) -> Vec:
    """SE(2) distance (thesis 3.3.2; OMPL's SE2 space weighs the same) of (n, 3) poses to one pose."""
    g = np.asarray(goal, dtype=float)
    p = np.atleast_2d(poses)
    return np.hypot(p[:, 0] - g[0], p[:, 1] - g[1]) + rotation_weight * np.abs(wrap_angle(p[:, 2] - g[2]))
