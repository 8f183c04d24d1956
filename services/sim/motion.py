"""Arm motions as a position-controlled UR executes them: synchronized joint moves, straight Cartesian moves,
waypoint paths, speed and servo modes, and decelerating stops. Pure logic: `step(dt)` returns joint targets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.sim import ur_kinematics as kin

MAX_JOINT_SPEED_RAD_S = math.pi  # UR5 datasheet: 180 deg/s on every joint


class MotionFault(RuntimeError):
    """The controller cannot follow the motion (out of reach, singular): a real UR stops the program."""


@dataclass
class Profile:
    """A 1-D trapezoidal profile over `length`: accelerate at `accel`, cruise at `speed`, brake to stop exactly at
    the end (closed form in time), or earlier with its own deceleration after `stop()`."""

    length: float
    speed: float
    accel: float
    t: float = 0.0
    s: float = 0.0
    sd: float = 0.0
    _stop: tuple[float, float, float, float] | None = None  # (t0, s0, sd0, decel)

    def __post_init__(self) -> None:
        self.speed = max(self.speed, 1e-9)
        self.accel = max(self.accel, 1e-9)
        peak = min(self.speed, math.sqrt(max(self.length, 0.0) * self.accel))
        self._peak = peak
        self._t_acc = peak / self.accel
        cruise = max(self.length - peak * peak / self.accel, 0.0)
        self._t_cruise = cruise / peak if peak > 0 else 0.0
        self.duration = 2 * self._t_acc + self._t_cruise

    def _nominal(self, t: float) -> tuple[float, float]:
        a, peak, ta, tc = self.accel, self._peak, self._t_acc, self._t_cruise
        if t <= 0:
            return 0.0, 0.0
        if t < ta:
            return 0.5 * a * t * t, a * t
        if t < ta + tc:
            return 0.5 * peak * ta + peak * (t - ta), peak
        if t < self.duration:
            rest = self.duration - t
            return self.length - 0.5 * a * rest * rest, a * rest
        return self.length, 0.0

    def step(self, dt: float) -> None:
        self.t += dt
        if self._stop is None:
            self.s, self.sd = self._nominal(self.t)
            return
        t0, s0, sd0, decel = self._stop
        tau = min(self.t - t0, sd0 / decel)
        self.s = min(self.length, s0 + sd0 * tau - 0.5 * decel * tau * tau)
        self.sd = max(sd0 - decel * tau, 0.0)

    def stop(self, decel: float) -> None:
        if self._stop is None:
            self._stop = (self.t, self.s, self.sd, max(decel, 1e-6))

    @property
    def done(self) -> bool:
        if self._stop is not None:
            return self.sd <= 0.0
        return self.t >= self.duration

    @property
    def fraction(self) -> float:
        return 1.0 if self.length <= 0 else self.s / self.length


class Motion:
    """One motion: advance by dt, return the joint target; `done` when finished."""

    progress: int = 0

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        raise NotImplementedError

    def stop(self, decel: float, cartesian: bool) -> None:
        raise NotImplementedError

    @property
    def done(self) -> bool:
        raise NotImplementedError


class JointMove(Motion):
    def __init__(self, q0: np.ndarray, q1: np.ndarray, speed: float, accel: float) -> None:
        self.q0, self.dq = np.array(q0, dtype=float), np.asarray(q1, dtype=float) - q0
        self.profile = Profile(float(np.max(np.abs(self.dq))), speed, accel)

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        self.profile.step(dt)
        return self.q0 + self.profile.fraction * self.dq

    def stop(self, decel: float, cartesian: bool) -> None:
        self.profile.stop(decel)

    @property
    def done(self) -> bool:
        return self.profile.done


class LinearMove(Motion):
    """A straight line of the TCP with a trapezoid on its length (or on the rotation angle if it only turns)."""

    def __init__(
        self,
        dh: kin.DH,
        tcp: np.ndarray,
        q0: np.ndarray,
        target_pose: np.ndarray,
        speed: float,
        accel: float,
        limit_rad: float,
    ) -> None:
        self.dh, self.tcp, self.limit_rad = dh, tcp, limit_rad
        t0 = kin.forward(dh, q0, tcp)
        t1 = kin.pose_to_matrix(target_pose)
        self.p0, self.dp = t0[:3, 3], t1[:3, 3] - t0[:3, 3]
        self.r0 = t0[:3, :3]
        self.drot = kin.matrix_to_rotvec(self.r0.T @ t1[:3, :3])
        dist = float(np.linalg.norm(self.dp))
        angle = float(np.linalg.norm(self.drot))
        length = dist if dist > 1e-6 else angle
        self.profile = Profile(length, speed, accel)
        if kin.inverse_near(dh, t1, q0, tcp, limit_rad) is None:
            raise MotionFault(f"movel target {np.round(target_pose, 4).tolist()} is out of reach")

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        self.profile.step(dt)
        f = self.profile.fraction
        t = np.eye(4)
        t[:3, :3] = self.r0 @ kin.rotvec_to_matrix(f * self.drot)
        t[:3, 3] = self.p0 + f * self.dp
        q_next = kin.inverse_tracking(self.dh, t, q, self.tcp, self.limit_rad)
        if q_next is None:
            raise MotionFault("movel left the workspace on its way")
        if np.max(np.abs(q_next - q)) > 2 * MAX_JOINT_SPEED_RAD_S * max(dt, 1e-3):
            raise MotionFault("movel passes too close to a singularity (joint speed limit)")
        return q_next

    def stop(self, decel: float, cartesian: bool) -> None:
        self.profile.stop(decel)

    @property
    def done(self) -> bool:
        return self.profile.done


@dataclass
class PathEntry:
    """One waypoint of an injected move path (`movel(p[...])` or `movej([...])`)."""

    kind: str  # "movel" | "movej"
    target: tuple[float, ...]
    speed: float
    accel: float
    progress: int = 0


class PathMove(Motion):
    """Waypoints one after another (blend radii are not modelled: each waypoint is reached)."""

    def __init__(self, controller: ArmController, entries: list[PathEntry]) -> None:
        self.controller = controller
        self.entries = list(entries)
        self.current: Motion | None = None
        self.stopping: tuple[float, bool] | None = None

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        if (self.current is None or self.current.done) and self.entries and self.stopping is None:
            entry = self.entries.pop(0)
            self.progress = entry.progress
            self.current = self.controller.make_move(entry.kind, np.array(entry.target), entry.speed, entry.accel, q)
        if self.current is None:
            return q
        return self.current.step(q, dt)

    def stop(self, decel: float, cartesian: bool) -> None:
        self.stopping = (decel, cartesian)
        if self.current is not None:
            self.current.stop(decel, cartesian)

    @property
    def done(self) -> bool:
        current_done = self.current is None or self.current.done
        return current_done and (not self.entries or self.stopping is not None)


class SpeedMove(Motion):
    """speedj / speedl: ramp to a joint or TCP velocity and hold it until stopped."""

    def __init__(self, controller: ArmController, velocity: np.ndarray, accel: float, cartesian: bool) -> None:
        self.controller, self.cartesian = controller, cartesian
        self.target = np.array(velocity, dtype=float)
        self.accel = accel
        self.velocity = np.zeros(6)
        self.stopping = False

    def update(self, velocity: np.ndarray, accel: float) -> None:
        self.target, self.accel, self.stopping = np.array(velocity, dtype=float), accel, False

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        goal = np.zeros(6) if self.stopping else self.target
        delta = np.clip(goal - self.velocity, -self.accel * dt, self.accel * dt)
        self.velocity = self.velocity + delta
        if not self.cartesian:
            return q + self.velocity * dt
        c = self.controller
        t = kin.forward(c.dh, q, c.tcp)
        t[:3, 3] += self.velocity[:3] * dt
        t[:3, :3] = kin.rotvec_to_matrix(self.velocity[3:] * dt) @ t[:3, :3]
        q_next = kin.inverse_tracking(c.dh, t, q, c.tcp, c.limit_rad)
        if q_next is None:
            raise MotionFault("speedl left the workspace")
        return q_next

    def stop(self, decel: float, cartesian: bool) -> None:
        self.stopping = True
        self.accel = max(decel, 1e-6)

    @property
    def done(self) -> bool:
        return self.stopping and not np.any(self.velocity)


class ServoMove(Motion):
    """servoj / servol: follow a stream of joint targets with a first-order lag of `lookahead_s`."""

    def __init__(self, target: np.ndarray, lookahead_s: float) -> None:
        self.target = np.array(target, dtype=float)
        self.lookahead_s = lookahead_s
        self.stopped = False

    def update(self, target: np.ndarray, lookahead_s: float) -> None:
        self.target, self.lookahead_s = np.array(target, dtype=float), lookahead_s

    def step(self, q: np.ndarray, dt: float) -> np.ndarray:
        if self.stopped:
            return q
        step = (self.target - q) * min(1.0, dt / max(self.lookahead_s, dt))
        limit = MAX_JOINT_SPEED_RAD_S * dt
        return q + np.clip(step, -limit, limit)

    def stop(self, decel: float, cartesian: bool) -> None:
        self.stopped = True

    @property
    def done(self) -> bool:
        return self.stopped


@dataclass
class ArmController:
    """The joint-target generator of the simulated controller. `q` is the commanded position."""

    dh: kin.DH
    q: np.ndarray
    limit_rad: float = 2 * math.pi
    tcp: np.ndarray = field(default_factory=lambda: np.zeros(6))
    motion: Motion | None = None
    qd: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def make_move(self, kind: str, target: np.ndarray, speed: float, accel: float, q: np.ndarray) -> Motion:
        if kind == "movej":
            return JointMove(q, kin.nearest_equivalent(target, target, self.limit_rad), speed, accel)
        return LinearMove(self.dh, self.tcp, q, target, speed, accel, self.limit_rad)

    def start(self, motion: Motion) -> None:
        self.motion = motion

    def step(self, dt: float) -> np.ndarray:
        if self.motion is not None:
            q_next = self.motion.step(self.q, dt)
            if np.any(np.abs(q_next) > self.limit_rad + 1e-9):
                self.motion = None
                raise MotionFault("joint limit reached")
            self.qd = (q_next - self.q) / dt
            self.q = q_next
            if self.motion.done:
                self.motion = None
        else:
            self.qd = np.zeros(6)
        return self.q

    def stop(self, decel: float, cartesian: bool) -> None:
        if self.motion is not None:
            self.motion.stop(decel, cartesian)

    def halt(self, q_actual: np.ndarray) -> None:
        """Protective stop: drop every motion and hold where the arm is."""
        self.motion = None
        self.q = np.array(q_actual, dtype=float)
        self.qd = np.zeros(6)

    @property
    def busy(self) -> bool:
        return self.motion is not None

    def tcp_pose(self, q: np.ndarray | None = None) -> np.ndarray:
        return kin.matrix_to_pose(kin.forward(self.dh, self.q if q is None else q, self.tcp))
