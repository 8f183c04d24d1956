"""UR forward and analytic inverse kinematics from the standard DH parameters (pure numpy, no I/O).

Poses are UR style: (x, y, z, rx, ry, rz) with a rotation vector (axis * angle), base frame, metres.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocols.se2 import wrap_angle

Mat = NDArray[np.float64]
ALPHA_RAD = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)


@dataclass(frozen=True)
class DH:
    """Standard DH lengths of a UR arm (Universal Robots' published DH tables), metres."""

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float

    @property
    def d(self) -> tuple[float, ...]:
        return (self.d1, 0.0, 0.0, self.d4, self.d5, self.d6)

    @property
    def a(self) -> tuple[float, ...]:
        return (0.0, self.a2, self.a3, 0.0, 0.0, 0.0)


#: Universal Robots' DH parameters for the UR5 (CB3) and UR5e
UR5 = DH(d1=0.089159, a2=-0.425, a3=-0.39225, d4=0.10915, d5=0.09465, d6=0.0823)
UR5E = DH(d1=0.1625, a2=-0.425, a3=-0.3922, d4=0.1333, d5=0.0997, d6=0.0996)
MODELS = {"ur5": UR5, "ur5e": UR5E}


def rotvec_to_matrix(rv: Mat | tuple[float, float, float]) -> Mat:
    r = np.asarray(rv, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def matrix_to_rotvec(m: Mat) -> Mat:
    cos = (np.trace(m) - 1.0) / 2.0
    angle = math.acos(max(-1.0, min(1.0, cos)))
    if angle < 1e-9:
        return np.zeros(3)
    if math.pi - angle < 1e-6:  # near pi: axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(m) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        for j in range(3):
            if j != i and m[i, j] + m[j, i] < 0:
                axis[j] = -axis[j]
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2 * math.sin(angle))
    return axis * angle


def pose_to_matrix(pose: Mat | tuple[float, ...]) -> Mat:
    p = np.asarray(pose, dtype=float)
    t = np.eye(4)
    t[:3, :3] = rotvec_to_matrix(p[3:6])
    t[:3, 3] = p[:3]
    return t


def matrix_to_pose(t: Mat) -> Mat:
    return np.concatenate([t[:3, 3], matrix_to_rotvec(t[:3, :3])])


def _dh_matrix(theta: float, d: float, a: float, alpha: float) -> Mat:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def dh_offset(dh: DH, i: int) -> Mat:
    """Fixed part of joint i's DH transform (Tz(d) Tx(a) Rx(alpha)): where frame i sits on link i."""
    return _dh_matrix(0.0, dh.d[i], dh.a[i], ALPHA_RAD[i])


def forward_chain(dh: DH, q: Mat | tuple[float, ...], tcp: Mat | tuple[float, ...] | None = None) -> Mat:
    """`forward` as the product of the six DH transforms: the definition, kept as the reference `forward` is
    tested against."""
    t = np.eye(4)
    for i in range(6):
        t = t @ _dh_matrix(float(q[i]), dh.d[i], dh.a[i], ALPHA_RAD[i])
    return t if tcp is None else t @ pose_to_matrix(tcp)


def _forward_rows(dh: DH, q: Sequence[float]) -> list[list[float]]:
    """The top three rows of the flange pose (floats): the closed form of the DH chain of a UR arm (joints 2-4
    parallel, so only q2+q3 and q2+q3+q4 appear)."""
    q1, q2, q3, q4, q5, q6 = q[:6]
    s1, c1, s5, c5, s6, c6 = math.sin(q1), math.cos(q1), math.sin(q5), math.cos(q5), math.sin(q6), math.cos(q6)
    s2, c2, s23, c23 = math.sin(q2), math.cos(q2), math.sin(q2 + q3), math.cos(q2 + q3)
    s234, c234 = math.sin(q2 + q3 + q4), math.cos(q2 + q3 + q4)
    d1, a2, a3, d4, d5, d6 = dh.d1, dh.a2, dh.a3, dh.d4, dh.d5, dh.d6
    u, w = s1 * s5 + c234 * c1 * c5, c1 * s5 - c234 * c5 * s1
    return [
        [c6 * u - s234 * c1 * s6, -s6 * u - s234 * c1 * c6, c5 * s1 - c234 * c1 * s5,
         d6 * (c5 * s1 - c234 * c1 * s5) + d4 * s1 + d5 * s234 * c1 + a2 * c1 * c2 + a3 * c1 * c23],
        [-c6 * w - s234 * s1 * s6, s6 * w - s234 * c6 * s1, -c1 * c5 - c234 * s1 * s5,
         -d6 * (c1 * c5 + c234 * s1 * s5) - d4 * c1 + d5 * s234 * s1 + a2 * c2 * s1 + a3 * c23 * s1],
        [c234 * s6 + s234 * c5 * c6, c234 * c6 - s234 * c5 * s6, -s234 * s5,
         d1 - d6 * s234 * s5 + a3 * s23 + a2 * s2 - d5 * c234],
    ]  # fmt: skip


def forward(dh: DH, q: Mat | tuple[float, ...], tcp: Mat | tuple[float, ...] | None = None) -> Mat:
    """4x4 pose of the TCP (flange if `tcp` is None) in the base frame, in closed form: 5 us instead of the DH
    chain's 25 us; equal to `forward_chain` to 1e-15 (tests/unit/sim/test_ur_kinematics.py). The sim runs it at
    every control tick."""
    t = np.array([*_forward_rows(dh, [float(v) for v in q[:6]]), [0.0, 0.0, 0.0, 1.0]])
    return t if tcp is None else t @ _tcp_matrix(tuple(float(v) for v in tcp))


@functools.lru_cache(maxsize=16)
def _tcp_matrix(tcp: tuple[float, ...]) -> Mat:
    return pose_to_matrix(tcp)


@functools.lru_cache(maxsize=16)
def _tcp_inverse(tcp: tuple[float, ...]) -> Mat:
    return np.asarray(np.linalg.inv(pose_to_matrix(tcp)), dtype=np.float64)


def inverse_all(dh: DH, target: Mat, tcp: Mat | tuple[float, ...] | None = None) -> list[Mat]:
    """All (up to 8) joint solutions in (-pi, pi] that put the TCP at the 4x4 `target`."""
    t = target if tcp is None else target @ np.linalg.inv(pose_to_matrix(tcp))
    d1, a2, a3, d4, d6 = dh.d1, dh.a2, dh.a3, dh.d4, dh.d6
    p05 = t @ np.array([0.0, 0.0, -d6, 1.0])
    r = math.hypot(p05[0], p05[1])
    if r < abs(d4) - 1e-12:
        return []
    phi = math.atan2(p05[1], p05[0])
    psi = math.acos(max(-1.0, min(1.0, d4 / r)))
    solutions: list[Mat] = []
    for q1 in (phi + psi + math.pi / 2, phi - psi + math.pi / 2):
        s1, c1 = math.sin(q1), math.cos(q1)
        c5 = (t[0, 3] * s1 - t[1, 3] * c1 - d4) / d6
        if abs(c5) > 1 + 1e-9:
            continue
        for q5 in (math.acos(max(-1.0, min(1.0, c5))), -math.acos(max(-1.0, min(1.0, c5)))):
            s5 = math.sin(q5)
            if abs(s5) < 1e-9:
                q6 = 0.0  # wrist singularity: q4 and q6 are coupled, pick q6 = 0
            else:
                q6 = math.atan2((-t[0, 1] * s1 + t[1, 1] * c1) / s5, (t[0, 0] * s1 - t[1, 0] * c1) / s5)
            t01 = _dh_matrix(q1, d1, 0.0, ALPHA_RAD[0])
            t45 = _dh_matrix(q5, dh.d5, 0.0, ALPHA_RAD[4])
            t56 = _dh_matrix(q6, d6, 0.0, ALPHA_RAD[5])
            t14 = np.linalg.inv(t01) @ t @ np.linalg.inv(t45 @ t56)
            px, pz = t14[0, 3], t14[1, 3]
            # t14's translation lies in link 1's x-y plane (rotation axis of joints 2-4 is z1)
            dist2 = px * px + pz * pz
            c3 = (dist2 - a2 * a2 - a3 * a3) / (2 * a2 * a3)
            if abs(c3) > 1 + 1e-9:
                continue
            for q3 in (math.acos(max(-1.0, min(1.0, c3))), -math.acos(max(-1.0, min(1.0, c3)))):
                q2 = math.atan2(pz, px) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
                t12 = _dh_matrix(q2, 0.0, a2, ALPHA_RAD[1])
                t23 = _dh_matrix(q3, 0.0, a3, ALPHA_RAD[2])
                t34 = np.linalg.inv(t12 @ t23) @ t14
                q4 = math.atan2(t34[1, 0], t34[0, 0])
                q = np.array([q1, q2, q3, q4, q5, q6])
                solutions.append(np.arctan2(np.sin(q), np.cos(q)))
    return [q for q in solutions if np.allclose(forward(dh, q), t, atol=1e-6)]


def _nearest_floats(q: Sequence[float], near: Sequence[float], limit_rad: float) -> list[float]:
    out = []
    for v, n in zip(q, near, strict=True):
        cand = v + 2 * math.pi * round((n - v) / (2 * math.pi))
        if abs(cand) > limit_rad:
            cand -= 2 * math.pi * math.copysign(1, cand)
        out.append(cand)
    return out


def nearest_equivalent(q: Mat, near: Mat, limit_rad: float = 2 * math.pi) -> Mat:
    """Shift each joint by multiples of 2 pi to land nearest `near`, staying within +-limit_rad."""
    return np.array(_nearest_floats([float(v) for v in q[:6]], [float(v) for v in near[:6]], limit_rad))


def inverse_near(
    dh: DH, target: Mat, near: Mat, tcp: Mat | tuple[float, ...] | None = None, limit_rad: float = 2 * math.pi
) -> Mat | None:
    """The solution closest (joint-space distance) to `near`, or None if the pose is out of reach."""
    best: Mat | None = None
    best_cost = math.inf
    for q in inverse_all(dh, target, tcp):
        qq = nearest_equivalent(q, near, limit_rad)
        cost = float(np.sum(np.abs(qq - near)))
        if cost < best_cost:
            best, best_cost = qq, cost
    return best


def _nearer(a: float, b: float, ref: float) -> float:
    """Of two angles, the one nearer `ref` (wrapped); `a` on a tie."""
    return a if abs(wrap_angle(a - ref)) <= abs(wrap_angle(b - ref)) else b


def inverse_tracking(
    dh: DH, target: Mat, near: Mat, tcp: Mat | tuple[float, ...] | None = None, limit_rad: float = 2 * math.pi
) -> Mat | None:
    """IK for a target close to the pose at `near` (a motion's next step): at each branch point take the
    candidate nearest `near`, so only one of the eight solutions is computed. Falls back to `inverse_near`.

    Scalar closed form (about 15 us; the 4x4 numpy version cost 77 us, most of it building small arrays): with
    q1, q5, q6 known, T14 = T01^-1 T T46^-1 is a rotation Rz(q2 + q3 + q4) Rx(pi/2) and a translation in link 1's
    x-y plane; only its entries (0,0), (1,0), (0,3), (1,3) are needed, expanded symbolically below."""
    t = target if tcp is None else target @ _tcp_inverse(tuple(float(v) for v in tcp))
    (t00, t01, t02, t03), (t10, t11, t12, t13), (t20, t21, t22, t23) = t.tolist()[:3]
    n = [float(v) for v in near[:6]]
    d1, a2, a3, d4, d5, d6 = dh.d1, dh.a2, dh.a3, dh.d4, dh.d5, dh.d6
    p05x, p05y = t03 - d6 * t02, t13 - d6 * t12
    r = math.hypot(p05x, p05y)
    if r < abs(d4):
        return inverse_near(dh, target, near, tcp, limit_rad)
    phi = math.atan2(p05y, p05x)
    psi = math.acos(max(-1.0, min(1.0, d4 / r)))
    q1 = _nearer(phi + psi + math.pi / 2, phi - psi + math.pi / 2, n[0])
    s1, c1 = math.sin(q1), math.cos(q1)
    acos5 = math.acos(max(-1.0, min(1.0, (t03 * s1 - t13 * c1 - d4) / d6)))
    q5 = _nearer(acos5, -acos5, n[4])
    s5, c5 = math.sin(q5), math.cos(q5)
    if abs(s5) < 1e-6:
        return inverse_near(dh, target, near, tcp, limit_rad)
    q6 = math.atan2((-t01 * s1 + t11 * c1) / s5, (t00 * s1 - t10 * c1) / s5)
    s6, c6 = math.sin(q6), math.cos(q6)
    xa, ya, za = t00 * c1 + t10 * s1, t01 * c1 + t11 * s1, t02 * c1 + t12 * s1
    r00 = xa * c5 * c6 - ya * s6 * c5 - za * s5
    r10 = t20 * c5 * c6 - t21 * s6 * c5 - t22 * s5
    px = d5 * (xa * s6 + ya * c6) - d6 * za + t03 * c1 + t13 * s1
    pz = -d1 + d5 * (t20 * s6 + t21 * c6) - d6 * t22 + t23
    c3 = (px * px + pz * pz - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    if abs(c3) > 1:
        return None
    acos3 = math.acos(c3)
    q3 = _nearer(acos3, -acos3, n[2])
    q2 = math.atan2(pz, px) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
    q4 = math.atan2(r10, r00) - q2 - q3
    q = _nearest_floats((q1, q2, q3, q4, q5, q6), n, limit_rad)
    rows = _forward_rows(dh, q)
    err = max(
        abs(a - b)
        for ra, rb in zip(rows, ((t00, t01, t02, t03), (t10, t11, t12, t13), (t20, t21, t22, t23)), strict=True)
        for a, b in zip(ra, rb, strict=True)
    )
    if not err <= 1e-6:  # NaN fails this too
        return inverse_near(dh, target, near, tcp, limit_rad)
    return np.array(q)
