"""Quasi-static pushing of a rectangle with an ellipsoidal limit surface (Lynch, Maekawa & Tanie 1992; Mason
1986): the analytic push model the learned ones are compared with (the anchor of Bauza & Rodriguez 2017), and a
predictor the planner can load like any other model artifact. Pure numpy, vectorised over a batch of pushes.

A push (thesis 3.1, object frame at P): a point pusher starts at the approach point A on the border and moves a
distance d along the inward normal turned by the push angle. Each of `steps` equal steps:
- the pusher's position in the object's current frame tells whether it touches the box (on or inside the outline,
  within `CONTACT_TOLERANCE_M`) and where: the nearest point of the nearest edge, with that edge's inward normal n;
- the support friction's limit surface is the ellipsoid fx^2/f_max^2 + fy^2/f_max^2 + m^2/m_max^2 = 1, so a
  wrench (fx, fy, m) on the box gives the twist (fx, fy, m / c^2), c = m_max / f_max (a length: the mean distance
  of the support pressure from the centre; half the diagonal when the box stands on its corners);
- motion cone: the twists of the pusher friction cone's edges n +- mu t; a pusher velocity inside their contact
  velocities sticks (the contact point moves with the pusher: Lynch's closed form), outside it slides along the
  nearer edge, the twist scaled so the contact's normal velocity matches the pusher's.
The support friction coefficient cancels out (quasi-static); only c and the pusher friction mu remain, fitted to
data by the learner.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocols.se2 import wrap_angle

Vec = NDArray[np.float64]

#: a pusher this far outside the outline still touches it (first-order integration leaves it off by a hair)
CONTACT_TOLERANCE_M = 2e-4


def sticking_twist(contact: Vec, pusher_velocity: Vec, c_m: float | Vec) -> Vec:
    """(n, 3) twists (vx, vy, omega; object frame) that move each contact point (n, 2) with the pusher (n, 2)."""
    x, y = contact[:, 0], contact[:, 1]
    vx_p, vy_p = pusher_velocity[:, 0], pusher_velocity[:, 1]
    c2 = np.asarray(c_m, dtype=float) ** 2
    den = c2 + x * x + y * y
    vx = ((c2 + x * x) * vx_p + x * y * vy_p) / den
    vy = (x * y * vx_p + (c2 + y * y) * vy_p) / den
    return np.stack([vx, vy, (x * vy - y * vx) / c2], axis=1)


def wrench_twist(contact: Vec, force: Vec, c_m: float | Vec) -> Vec:
    """(n, 3) twist directions of forces (n, 2) applied at the contact points: the limit surface's normal."""
    moment = contact[:, 0] * force[:, 1] - contact[:, 1] * force[:, 0]
    return np.stack([force[:, 0], force[:, 1], moment / np.asarray(c_m, dtype=float) ** 2], axis=1)


def contact_velocity(twist: Vec, contact: Vec) -> Vec:
    return np.stack([twist[:, 0] - twist[:, 2] * contact[:, 1], twist[:, 1] + twist[:, 2] * contact[:, 0]], axis=1)


def _cross(a: Vec, b: Vec) -> Vec:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def pushed_twist(contact: Vec, normal: Vec, pusher_velocity: Vec, c_m: float | Vec, mu: float | Vec) -> Vec:
    """(n, 3) object twists for pusher velocities at contacts with inward normals (all object frame, (n, 2))."""
    tangent = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
    mu_col = np.asarray(mu, dtype=float)
    mu_col = mu_col[:, None] if mu_col.ndim else mu_col
    left, right = normal + mu_col * tangent, normal - mu_col * tangent
    tw_l, tw_r = wrench_twist(contact, left, c_m), wrench_twist(contact, right, c_m)
    v_l, v_r = contact_velocity(tw_l, contact), contact_velocity(tw_r, contact)
    # inside the cone from v_r (clockwise edge) to v_l: on the left of v_r and on the right of v_l
    inside = (_cross(v_r, pusher_velocity) >= 0) & (_cross(pusher_velocity, v_l) >= 0)
    stick = sticking_twist(contact, pusher_velocity, c_m)
    beyond_left = _cross(v_l, pusher_velocity) > 0
    edge_twist = np.where(beyond_left[:, None], tw_l, tw_r)
    edge_v = np.where(beyond_left[:, None], v_l, v_r)
    along_n = np.einsum("ij,ij->i", edge_v, normal)
    scale = np.einsum("ij,ij->i", pusher_velocity, normal) / np.where(np.abs(along_n) > 1e-12, along_n, 1e-12)
    slide = edge_twist * scale[:, None]
    twist = np.where(inside[:, None], stick, slide)
    pushing = np.einsum("ij,ij->i", pusher_velocity, normal) > 0  # moving into the box, else no force
    return np.where(pushing[:, None], twist, 0.0)


def _nearest_edge(points: Vec, half_l: float, half_w: float) -> tuple[Vec, Vec, Vec]:
    """For points (n, 2) in the object frame: whether each touches the outline, the nearest outline point and
    that edge's inward normal."""
    x, y = points[:, 0], points[:, 1]
    # distance to each edge's line, inside positive: +x face, -x, +y, -y
    depth = np.stack([half_l - x, half_l + x, half_w - y, half_w + y], axis=1)
    edge = np.argmin(depth, axis=1)
    normals = np.array([(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)])
    normal = normals[edge]
    on_edge = points + (depth[np.arange(len(points)), edge])[:, None] * -normal
    on_edge[:, 0] = np.clip(on_edge[:, 0], -half_l, half_l)
    on_edge[:, 1] = np.clip(on_edge[:, 1], -half_w, half_w)
    outside = np.maximum(np.abs(x) - half_l, 0.0) ** 2 + np.maximum(np.abs(y) - half_w, 0.0) ** 2
    touching = outside <= CONTACT_TOLERANCE_M**2
    return touching, on_edge, normal


def predict_transforms(
    inputs: Vec,
    length_m: float,
    width_m: float,
    c_m: float | Vec,
    pusher_friction: float | Vec,
    steps: int = 40,
) -> Vec:
    """(n, 3) transforms (x_T, y_T, gamma_T) P -> P' in P's frame for (n, 5) thesis inputs (x_A, y_A, alpha,
    beta, d); `c_m` and `pusher_friction` one for all or one per push (a fit tries many at once)."""
    x = np.atleast_2d(np.asarray(inputs, dtype=float))
    if x.shape[1] != 5:
        raise ValueError(f"inputs must be (n, 5) rows of x_A, y_A, alpha, beta, d; got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("inputs hold NaN or infinite values")
    c_arr, mu_arr = np.asarray(c_m, dtype=float), np.asarray(pusher_friction, dtype=float)
    if any(a.ndim and a.shape != (len(x),) for a in (c_arr, mu_arr)):
        raise ValueError(f"c and mu: one value or one per push ({len(x)}); got {c_arr.shape} and {mu_arr.shape}")
    finite = np.all(np.isfinite(c_arr)) and np.all(np.isfinite(mu_arr))
    if not (finite and np.all(c_arr > 0) and np.all(mu_arr >= 0) and length_m > 0 and width_m > 0 and steps >= 1):
        raise ValueError(f"limit surface parameters out of range: c {c_m} m, mu {pusher_friction}, steps {steps}")
    n = len(x)
    heading = x[:, 2] + x[:, 3]
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    ds = x[:, 4] / steps
    pusher = x[:, :2].copy()  # in P's frame
    pose = np.zeros((n, 3))  # the box in P's frame
    half_l, half_w = length_m / 2, width_m / 2
    for _ in range(steps):
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        rel = pusher - pose[:, :2]
        local = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
        v_local = np.stack([c * direction[:, 0] + s * direction[:, 1], -s * direction[:, 0] + c * direction[:, 1]], 1)
        touching, contact, normal = _nearest_edge(local, half_l, half_w)
        twist = pushed_twist(contact, normal, v_local, c_arr, mu_arr) * (ds * touching)[:, None]
        # the twist's displacement (object frame) into P's frame
        pose[:, 0] += c * twist[:, 0] - s * twist[:, 1]
        pose[:, 1] += s * twist[:, 0] + c * twist[:, 1]
        pose[:, 2] += twist[:, 2]
        pusher += direction * ds[:, None]
    pose[:, 2] = wrap_angle(pose[:, 2])
    return pose
