"""The thesis 3.1 push parameterisation, shared by everything that makes, executes or learns pushes: the border of
the box footprint mapped to [0, 1) (approach point A and its inward normal n), the push angle beta and the
distance d, where the push runs in the table frame, and the sampling ranges of thesis table 3.1 by protocol.
Pure maths, no I/O."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from protocols.messages.push import PUSH_ANGLE_LIMIT_RAD, ObjectVariant, PushSpec
from protocols.se2 import SE2Pose, wrap_angle

#: the robot keeps the pusher this far inside the table edge (the robot service's `table_margin_m` default; the
#: planner plans with the same margin)
ROBOT_TABLE_MARGIN_M = 0.02
#: a push starts this far before its approach point (the robot service's `setback_m` default: the push speed is
#: reached within 0.2 mm, and 1.5 cm covers localisation and pusher errors of a few mm)
ROBOT_SETBACK_M = 0.015


@dataclass(frozen=True)
class Footprint:
    """The object's outline on the table: a length x width rectangle centred on the object frame, length along x."""

    length_m: float
    width_m: float

    @property
    def perimeter_m(self) -> float:
        return 2 * (self.length_m + self.width_m)

    def _edges(self) -> tuple[tuple[tuple[float, float], tuple[float, float], float, float], ...]:
        """(start point, direction, inward normal, length), walking counter-clockwise from the middle of -y."""
        hl, hw = self.length_m / 2, self.width_m / 2
        return (
            ((0.0, -hw), (1.0, 0.0), math.pi / 2, hl),
            ((hl, -hw), (0.0, 1.0), math.pi, self.width_m),
            ((hl, hw), (-1.0, 0.0), -math.pi / 2, self.length_m),
            ((-hl, hw), (0.0, -1.0), 0.0, self.width_m),
            ((-hl, -hw), (1.0, 0.0), math.pi / 2, hl),
        )

    def border_point(self, u: float) -> tuple[float, float, float]:
        """Approach point (x, y, object frame) and inward normal angle alpha for a border parameter u in [0, 1)
        (thesis 3.2.2: 'the border is mapped to a value range from 0 to 1')."""
        if not math.isfinite(u):
            raise ValueError(f"border parameter must be finite, got {u}")
        s = (u % 1.0) * self.perimeter_m
        for (x0, y0), (dx, dy), normal, edge in self._edges():
            if s <= edge:
                return x0 + dx * s, y0 + dy * s, normal
            s -= edge
        return 0.0, -self.width_m / 2, math.pi / 2

    def border_points(self, u: ArrayLike) -> np.ndarray:
        """`border_point` for many border parameters at once: (n, 3) rows of x, y (object frame) and alpha."""
        s = (np.asarray(u, dtype=float) % 1.0) * self.perimeter_m
        if not np.isfinite(s).all():
            raise ValueError("border parameters must be finite")
        out = np.empty((len(s), 3))
        out[:] = (0.0, -self.width_m / 2, math.pi / 2)
        left = np.ones(len(s), dtype=bool)  # the first edge that holds a point takes it, as in border_point
        for (x0, y0), (dx, dy), normal, edge in self._edges():
            on = left & (s <= edge)
            left &= ~on
            t = s[on]
            out[on, 0], out[on, 1], out[on, 2] = x0 + dx * t, y0 + dy * t, normal
            s = s - edge
        return out

    def border_param(self, x_m: float, y_m: float) -> float:
        """The border parameter of the border point nearest (x, y) (object frame): the inverse of border_point."""
        travelled = 0.0
        best_u, best_d = 0.0, math.inf
        for (x0, y0), (dx, dy), _, edge in self._edges():
            t = min(max((x_m - x0) * dx + (y_m - y0) * dy, 0.0), edge)
            d = math.hypot(x0 + dx * t - x_m, y0 + dy * t - y_m)
            if d < best_d - 1e-12:
                best_u, best_d = (travelled + t) / self.perimeter_m, d
            travelled += edge
        return best_u % 1.0

    def corners(self, pose: SE2Pose) -> np.ndarray:
        """The four corners (4, 2) in the table frame for the object at `pose`, counter-clockwise."""
        hl, hw = self.length_m / 2, self.width_m / 2
        return pose.transform_points([(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)])


def push_spec(footprint: Footprint, border_param: float, push_angle_rad: float, distance_m: float) -> PushSpec:
    """The PushSpec message of a push given by its border parameter, angle and distance."""
    x, y, normal = footprint.border_point(border_param)
    return PushSpec(
        border_param=border_param % 1.0,
        approach_x_m=x,
        approach_y_m=y,
        approach_normal_rad=normal,
        push_angle_rad=push_angle_rad,
        distance_m=distance_m,
    )


def push_direction_rad(push: PushSpec) -> float:
    """The push direction v in the object frame: the inward normal turned by the push angle."""
    return float(wrap_angle(push.approach_normal_rad + push.push_angle_rad))


@dataclass(frozen=True)
class TablePushLine:
    """Where a push runs on the table: the approach point A, the pusher centre when its surface touches A
    (`pusher_radius_m` back along the normal), and the heading, all in the table frame."""

    approach_m: tuple[float, float]
    contact_m: tuple[float, float]
    direction_rad: float
    normal_rad: float

    def along(self, distance_m: float) -> tuple[float, float]:
        """The pusher centre `distance_m` past (or, negative, before) its contact point."""
        c, s = math.cos(self.direction_rad), math.sin(self.direction_rad)
        return (self.contact_m[0] + distance_m * c, self.contact_m[1] + distance_m * s)


def table_push_line(object_pose: SE2Pose, push: PushSpec, pusher_radius_m: float) -> TablePushLine:
    ax, ay = object_pose.transform_point(push.approach_x_m, push.approach_y_m)
    normal = object_pose.rotate_angle(push.approach_normal_rad)
    nx, ny = math.cos(normal), math.sin(normal)
    contact = (ax - pusher_radius_m * nx, ay - pusher_radius_m * ny)
    return TablePushLine((ax, ay), contact, object_pose.rotate_angle(push_direction_rad(push)), normal)


# --- thesis table 3.1: exploration protocols ------------------------------------------------------------------------
@dataclass(frozen=True)
class ExplorationProtocol:
    """How pushes are drawn (thesis table 3.1): border parameter U(0, 1) and angle U(-0.5, 0.5) rad in all
    protocols; the distance fixed or U(min, max); the object variant pushed."""

    number: int
    distance_m: float | tuple[float, float]
    object_variant: ObjectVariant


PROTOCOLS: dict[int, ExplorationProtocol] = {
    1: ExplorationProtocol(1, 0.03, "A"),
    2: ExplorationProtocol(2, (0.005, 0.03), "A"),
    3: ExplorationProtocol(3, (0.005, 0.03), "B"),
    4: ExplorationProtocol(4, (0.005, 0.03), "C"),
}


def sample_push(rng: np.random.Generator, footprint: Footprint, distance_m: float | tuple[float, float]) -> PushSpec:
    """A push drawn as in thesis table 3.1: approach uniform on the border, angle U(-0.5, 0.5) rad, and a fixed
    distance or one drawn from U(min, max)."""
    u = float(rng.uniform())
    beta = float(rng.uniform(-PUSH_ANGLE_LIMIT_RAD, PUSH_ANGLE_LIMIT_RAD))
    d = float(rng.uniform(*distance_m)) if isinstance(distance_m, tuple) else float(distance_m)
    return push_spec(footprint, u, beta, d)


def sample_protocol_push(rng: np.random.Generator, footprint: Footprint, protocol: int) -> PushSpec:
    try:
        chosen = PROTOCOLS[protocol]
    except KeyError:
        raise ValueError(f"exploration protocol must be one of {sorted(PROTOCOLS)}, not {protocol}") from None
    return sample_push(rng, footprint, chosen.distance_m)


def thesis_inputs(pushes: Sequence[PushSpec]) -> np.ndarray:
    """(n, 5) thesis inputs (x_A, y_A, alpha, beta, d) of `pushes`, as the push models take them (thesis 3.3.1)."""
    return np.array(
        [(p.approach_x_m, p.approach_y_m, p.approach_normal_rad, p.push_angle_rad, p.distance_m) for p in pushes],
        dtype=float,
    ).reshape(-1, 5)
