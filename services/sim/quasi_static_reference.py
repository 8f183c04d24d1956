"""Rigid quasi-static pushing of a rectangle by a round pusher, with Coulomb friction at the pusher and at a set of
support points (Mason 1986; Lynch & Mason 1996): the reference the MuJoCo cell is checked against.

Written from the mechanics, independently of the sim: numpy only, nothing of `services.sim` is imported (a test
checks it), no MuJoCo. Each step solves the instantaneous motion of the object for the pusher's velocity:

- sticking: the object's material point under the pusher moves with the pusher; of the one-parameter family of
  such twists the one that dissipates least support-friction power is the quasi-static one (maximum dissipation,
  limit-surface normality). It holds if the pusher force that balances the support friction lies in the pusher's
  friction cone.
- sliding: otherwise the pusher force lies on the violated edge `d = n + s mu_p t` of the cone; the twist
  minimising the dissipation subject to `d . v_contact = const` has its frictional wrench along that force line
  (its KKT condition), scaled so the normal velocity matches the pusher's.

The support friction coefficient cancels out of quasi-static motion (it scales every force alike), so only the
relative loads of the support points matter. Loads on four corners follow a rigid box on four equal springs
(linear in the centre of mass); "uniform" is a fine grid of equally loaded points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class SupportModel:
    """Support points of the footprint (object frame, m) and their share of the weight (sums to 1)."""

    name: str
    points_m: Vec  # (n, 2)
    loads: Vec  # (n,)


def corner_supports(length_m: float, width_m: float, com_m: tuple[float, float] = (0.0, 0.0)) -> SupportModel:
    """Four corners; loads of a rigid plate on four equal springs carrying a weight at `com_m`."""
    hl, hw = length_m / 2, width_m / 2
    pts = np.array([(sx * hl, sy * hw) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))], dtype=float)
    cx, cy = com_m
    loads = 0.25 + pts[:, 0] * cx / (4 * hl * hl) + pts[:, 1] * cy / (4 * hw * hw)
    if np.any(loads < 0):
        raise ValueError(f"centre of mass {com_m} lifts a corner: loads {loads}")
    return SupportModel("four corners", pts, loads / loads.sum())


def uniform_supports(length_m: float, width_m: float, per_side: tuple[int, int] = (46, 32)) -> SupportModel:
    """Uniform pressure over the footprint: cell centres of a fine grid, equally loaded."""
    nx, ny = per_side
    xs = (np.arange(nx) + 0.5) / nx * length_m - length_m / 2
    ys = (np.arange(ny) + 0.5) / ny * width_m - width_m / 2
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    return SupportModel("uniform", pts, np.full(len(pts), 1.0 / len(pts)))


@dataclass(frozen=True)
class ReferencePush:
    """Object motion in the object's frame at the start (m, rad) and the pusher's slip along the edge (m)."""

    forward_m: float  # along the push direction
    sideways_m: float  # perpendicular to it (left of the push direction positive)
    rotation_rad: float
    slip_m: float  # contact point moved along the face between first contact and the end (object frame)
    sticking_fraction: float  # of the steps in contact


def _rot(theta: float) -> Vec:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _point_jacobians(points: Vec, origin: Vec) -> Vec:
    """(n, 2, 3): velocity of each point = J @ (vx, vy, omega) for a twist about `origin`."""
    r = points - origin
    jac = np.zeros((len(points), 2, 3))
    jac[:, 0, 0] = 1.0
    jac[:, 1, 1] = 1.0
    jac[:, 0, 2] = -r[:, 1]
    jac[:, 1, 2] = r[:, 0]
    return jac


def _min_dissipation(jac: Vec, loads: Vec, t0: Vec, basis: Vec, eps: float) -> Vec:
    """The twist t0 + basis @ z minimising sum_i load_i |J_i t| (smoothed by eps), by damped Newton."""
    z = np.zeros(basis.shape[1])
    a = jac @ basis  # (n, 2, k)
    b = jac @ t0  # (n, 2)

    def cost(zz: Vec) -> float:
        v = b + a @ zz
        return float(loads @ np.sqrt(np.einsum("ij,ij->i", v, v) + eps * eps))

    current = cost(z)
    for _ in range(100):
        v = b + a @ z
        rho = np.sqrt(np.einsum("ij,ij->i", v, v) + eps * eps)
        u = v / rho[:, None]
        grad = np.einsum("i,ijk,ij->k", loads, a, u)
        # Hessian of |v|: (I - u u^T) / rho
        proj = np.eye(2)[None] - u[:, :, None] * u[:, None, :]
        hess = np.einsum("i,ijk,ijl,ilm->km", loads / rho, a, proj, a)
        step = np.linalg.solve(hess + 1e-12 * np.eye(len(z)), -grad)
        scale = 1.0
        while scale > 1e-8:
            trial = z + scale * step
            value = cost(trial)
            if value <= current:
                break
            scale *= 0.5
        z, previous, current = trial, current, value
        if previous - current <= 1e-15 * max(previous, 1e-300) and np.linalg.norm(scale * step) < 1e-12:
            break
    return t0 + basis @ z


def _null_basis(row: Vec) -> Vec:
    _, _, vt = np.linalg.svd(row[None, :])
    return vt[1:].T  # (3, 2)


def _twist(
    support: Vec, loads: Vec, centre: Vec, contact: Vec, normal: Vec, v_pusher: Vec, mu_pusher: float
) -> tuple[Vec, bool]:
    """Object twist about `centre` for a pusher moving at `v_pusher` touching `contact` (normal into the object)."""
    jac = _point_jacobians(support, centre)
    jc = _point_jacobians(contact[None], centre)[0]
    scale = float(np.linalg.norm(v_pusher))
    eps = 1e-9 * scale
    # sticking: J_c t = v_p  ->  t = t_p + omega * e, with t_p the translation at v_p
    t_p = np.array([v_pusher[0], v_pusher[1], 0.0])
    e = np.array([contact[1] - centre[1], -(contact[0] - centre[0]), 1.0])  # rotation about the contact point
    t = _min_dissipation(jac, loads, t_p, e[:, None], eps)
    v = jac @ t
    u = v / np.sqrt(np.einsum("ij,ij->i", v, v) + eps * eps)[:, None]
    force = loads @ u  # pusher force on the object (support friction per unit weight and mu_s, reversed)
    tangent = np.array([-normal[1], normal[0]])
    fn, ft = float(force @ normal), float(force @ tangent)
    if fn > 0 and abs(ft) <= mu_pusher * fn * (1 + 1e-9):
        return t, True
    side = math.copysign(1.0, ft)
    d = normal + side * mu_pusher * tangent
    row = jc.T @ d
    t0 = row / float(row @ row)
    t = _min_dissipation(jac, loads, t0, _null_basis(row), eps)
    normal_speed = float(normal @ (jc @ t))
    return t * (float(normal @ v_pusher) / normal_speed), False


def simulate_push(
    length_m: float,
    width_m: float,
    support: SupportModel,
    pusher_radius_m: float,
    mu_pusher: float,
    contact_offset_m: float,
    push_angle_rad: float = 0.0,
    travel_m: float = 0.03,
    step_m: float = 1e-4,
) -> ReferencePush:
    """Push the box (centre at the origin, yaw 0) on its long side facing -y: the pusher (a disc of
    `pusher_radius_m`) first touches that face at x = `contact_offset_m`, heading into the box at `push_angle_rad`
    from the inward normal (+y), and travels `travel_m` after first contact."""
    hl, hw = length_m / 2, width_m / 2
    half = np.array([hl, hw])
    heading = _rot(push_angle_rad) @ np.array([0.0, 1.0])
    pusher = np.array([contact_offset_m, -hw - pusher_radius_m])  # touching, centre on the face normal
    pose = np.zeros(3)  # x, y, yaw of the box in the table frame
    first_contact: Vec | None = None
    last_contact = np.zeros(2)
    in_contact = sticking = 0
    n_steps = round(travel_m / step_m)
    for _ in range(n_steps):
        pusher = pusher + heading * step_m
        rot = _rot(pose[2])
        local = rot.T @ (pusher - pose[:2])
        nearest = np.clip(local, -half, half)
        gap = float(np.linalg.norm(local - nearest)) - pusher_radius_m
        if gap >= 0 or not np.any(np.abs(local) > half):
            continue  # not touching (or the pusher is inside the box: never happens for a push from outside)
        normal_local = (nearest - local) / np.linalg.norm(nearest - local)
        contact = pose[:2] + rot @ nearest
        normal = rot @ normal_local
        points = support.points_m @ rot.T + pose[:2]
        # the contact point follows the pusher's tangential step and is pushed out of the overlap (-gap) this made
        step = heading * step_m
        v_target = step - normal * (float(step @ normal) + gap)
        twist, stuck = _twist(points, support.loads, pose[:2], contact, normal, v_target, mu_pusher)
        pose = pose + twist
        in_contact += 1
        sticking += int(stuck)
        last_contact = nearest
        if first_contact is None:
            first_contact = nearest
    if first_contact is None:
        raise ValueError("the pusher never touched the box")
    forward_axis = heading
    side_axis = np.array([-heading[1], heading[0]])
    tangent_local = np.array([1.0, 0.0])
    return ReferencePush(
        forward_m=float(pose[:2] @ forward_axis),
        sideways_m=float(pose[:2] @ side_axis),
        rotation_rad=float(pose[2]),
        slip_m=float(abs((last_contact - first_contact) @ tangent_local)),
        sticking_fraction=sticking / max(in_contact, 1),
    )
