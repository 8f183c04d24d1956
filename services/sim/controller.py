"""The simulated UR controller: registers, the running control script, the motion generator, safety state.
The physics loop calls `cycle()` once per control period; servers and the bus read `state()` at any time."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.control_script import ControlScript
from services.sim.controller_io import IoSnapshot
from services.sim.motion import ArmController, MotionFault, ServoMove, SpeedMove
from services.sim.registers import RegisterStore
from services.sim.robot_state import RobotState
from services.sim.script_upload import ScriptProgram

log = logging.getLogger("pushlab.sim.controller")


@dataclass(frozen=True)
class _StateIngredients:
    """What one control tick saw, copied (cheap); the RobotState with its poses is made from it on demand."""

    time_s: float
    q_actual: np.ndarray
    qd_actual: np.ndarray
    target: np.ndarray
    qd_target: np.ndarray
    qdd_target: np.ndarray
    tcp: np.ndarray
    protective_stop: bool
    program_running: bool
    io: IoSnapshot

    def state(self, dh: kin.DH) -> RobotState:
        actual = kin.forward(dh, self.q_actual, self.tcp)
        target = kin.forward(dh, self.target, self.tcp)
        actual_pose, target_pose = kin.matrix_to_pose(actual), kin.matrix_to_pose(target)
        return RobotState(
            timestamp_s=self.time_s,
            actual_q=tuple(self.q_actual.tolist()),
            actual_qd=tuple(self.qd_actual.tolist()),
            target_q=tuple(self.target.tolist()),
            target_qd=tuple(self.qd_target.tolist()),
            target_qdd=tuple(self.qdd_target.tolist()),
            actual_tcp_pose=tuple(actual_pose.tolist()),
            target_tcp_pose=tuple(target_pose.tolist()),
            actual_tcp_speed=_tcp_speed(dh, actual, self.q_actual, self.qd_actual, self.tcp),
            target_tcp_speed=_tcp_speed(dh, target, self.target, self.qd_target, self.tcp),
            tcp_offset=tuple(self.tcp.tolist()),
            protective_stop=self.protective_stop,
            program_running=self.program_running,
            io=self.io,
        )


#: the joint-space step of the TCP speed's difference quotient (s): 1e-4 s at 3 rad/s is 0.3 mrad
_SPEED_STEP_S = 1e-4


def _tcp_speed(dh: kin.DH, at: np.ndarray, q: np.ndarray, qd: np.ndarray, tcp: np.ndarray) -> tuple[float, ...]:
    """The TCP's speed in the base frame as a UR reports it: linear m/s, then angular rad/s (the Jacobian times
    the joint speeds, by a difference quotient: one forward kinematics more)."""
    if not np.any(qd):
        return (0.0,) * 6
    ahead = kin.forward(dh, q + qd * _SPEED_STEP_S, tcp)
    linear = (ahead[:3, 3] - at[:3, 3]) / _SPEED_STEP_S
    angular = kin.matrix_to_rotvec(ahead[:3, :3] @ at[:3, :3].T) / _SPEED_STEP_S
    return tuple(float(v) for v in (*linear, *angular))


class SimController:
    def __init__(
        self,
        dh: kin.DH,
        q0: np.ndarray,
        joint_limit_rad: float = 2 * math.pi,
        watchdog_decel_rad_s2: float = 10.0,
        stop_on_client_disconnect: bool = False,
    ) -> None:
        self.dh = dh
        self.watchdog_decel_rad_s2 = watchdog_decel_rad_s2
        self.stop_on_client_disconnect = stop_on_client_disconnect  # sim-only safety beyond UR's (off: as a UR)
        self.watchdog_stops = 0
        #: whether RTDE input has arrived that the server has not applied yet (the server sets it): a UR applies
        #: a package as it arrives, so a watchdog does not trip while one waits in this process's queue
        self.inputs_in_flight: Callable[[], bool] = lambda: False
        self._ignored_violations: set[str] = set()
        #: called with the reason when the watchdog stops the arm (the sim publishes it as an event)
        self.on_watchdog: Callable[[str], None] = lambda why: None
        self._tripped_script: ControlScript | None = None  # the program the watchdog stops once the arm is at rest
        self.registers = RegisterStore()
        self.arm = ArmController(dh, np.array(q0, dtype=float), joint_limit_rad)
        self.script: ControlScript | None = None
        self.protective_stop = False
        self.protective_stop_count = 0
        self.messages: deque[str] = deque(maxlen=100)
        self._pending: ScriptProgram | None = None
        self._stop_requested = False
        self._lock = threading.Lock()
        self._q_actual = np.array(q0, dtype=float)
        self._qd_actual = np.zeros(6)
        self._time_s = 0.0
        self._prev_qd = np.zeros(6)
        self._since_snapshot_s = 0.0
        self._target = np.array(q0, dtype=float)
        self._increment = np.zeros(6)
        self._ingredients = self._take_ingredients(np.zeros(6))
        self._state: RobotState | None = None
        #: called after a protective stop is released (the cell lets the arm move away from what it touched)
        self.on_unlock: Callable[[], None] = lambda: None

    # --- called from server threads -----------------------------------------------------------------
    def load_program(self, program: ScriptProgram) -> None:
        with self._lock:
            self._pending = program

    def stop_program(self) -> None:
        with self._lock:
            self._stop_requested = True

    def unlock_protective_stop(self) -> None:
        self.on_unlock()  # first: the cell excuses what the arm touches now before a tick can see it released
        with self._lock:
            if self.protective_stop:
                log.info("protective stop released from the dashboard")
            self.protective_stop = False

    def protective_stopped(self) -> bool:
        return self.protective_stop

    def trigger_protective_stop(self, reason: str) -> None:
        with self._lock:
            if not self.protective_stop:
                self.protective_stop = True
                self.protective_stop_count += 1
                self.messages.append(f"protective stop: {reason}")
                log.warning("protective stop: %s", reason)
            self.arm.halt(self._q_actual)
            self._target, self._increment = self.arm.q.copy(), np.zeros(6)

    def state(self) -> RobotState:
        """The state as of the last control tick. Its poses (forward kinematics) are computed when someone reads
        it, once per tick: a reader at 125 Hz wall time costs the same at any real-time factor."""
        ingredients = self._ingredients
        state = self._state
        if state is None or state.timestamp_s != ingredients.time_s:
            state = ingredients.state(self.dh)
            self._state = state
        return state

    def program_running(self) -> bool:
        return self._ingredients.program_running

    # --- called by the physics loop once per control period ---------------------------------------------
    def cycle(
        self,
        dt_s: float,
        q_actual: np.ndarray,
        qd_actual: np.ndarray,
        control_tick: bool = True,
        steps_per_tick: int = 1,
    ) -> np.ndarray:
        """One physics step of the controller; return the joint targets for the servos.

        On a control tick (once per control period, `steps_per_tick` physics steps) the control script runs
        once and the motion generator computes the next waypoint a period ahead; between ticks the targets
        are interpolated linearly, as a real controller's servo interpolates its planner's output."""
        with self._lock:
            self._q_actual, self._qd_actual = q_actual, qd_actual
            if control_tick:
                self._control_tick(dt_s * steps_per_tick, steps_per_tick)
            if not self.protective_stop:
                self._target = self._target + self._increment
            self._time_s += dt_s
            return self._target

    def _control_tick(self, period_s: float, steps: int) -> None:
        if self._stop_requested and self.script is not None:
            self.script.running = False
        self._stop_requested = False
        if self._pending is not None:
            self.script = ControlScript(
                self._pending,
                self.registers,
                self.arm,
                lambda: self._q_actual,
                lambda: self.protective_stop,
                self.messages.append,
            )
            self._pending = None
        if self.script is not None:
            if not self._watch_inputs():
                self.script.cycle()
            if not self.script.running and self.arm.busy:
                self.arm.halt(self._q_actual)
        if self.protective_stop:
            self._target, self._increment = self.arm.q.copy(), np.zeros(6)
        else:
            start = self.arm.q.copy()
            try:
                q_next = self.arm.step(period_s * self._motion_time_scale())
            except MotionFault as exc:
                if self.script is not None:
                    self.script._fault(str(exc))
                q_next = self.arm.q
            self._target = start
            self._increment = (q_next - start) / steps
        self._since_snapshot_s += period_s
        self._ingredients = self._take_ingredients(self.arm.q)

    def _watch_inputs(self) -> bool:
        """The program's RTDE watchdogs (URScript rtde_set_watchdog, armed by ur_rtde's setWatchdog): an armed
        input not updated within its period trips it; action "stop" stops the arm (a servo motion at once, others
        at the watchdog's deceleration) and then the program, which the next client uploads again, so stale
        registers never move the arm. Beyond UR, the sim-only `stop_on_client_disconnect` option trips the same
        way when the client holding the program's command register disconnects while the arm moves. True while
        it holds the program (which must not run: its registers would command the arm again)."""
        script, regs, motion = self.script, self.registers, self.arm.motion
        assert script is not None
        if self._tripped_script is not None:
            if self.arm.busy:
                return True  # the arm still stopping: no program drives it
            tripped, self._tripped_script = self._tripped_script, None
            if script is not tripped:
                return False  # a program uploaded meanwhile (the next client): it runs, it is not stopped
            script.running = False
            return True
        if not script.running:
            return False
        why = self._watchdog_violation(script, time.monotonic())
        commander_gone = f"input_int_register_{script.program.int_offset}" in regs.released_inputs
        if why is None and self.stop_on_client_disconnect and motion is not None and commander_gone:
            why = (
                "the commanding RTDE client disconnected while the arm moved (sim-only option "
                "stop_on_client_disconnect; a UR keeps the program running)"
            )
        if why is None:
            return False
        self._tripped_script = script
        self.watchdog_stops += 1
        self.arm.stop(self.watchdog_decel_rad_s2, isinstance(motion, SpeedMove) and motion.cartesian)
        self.messages.append(f"rtde watchdog: {why}: arm stopped")
        log.warning("rtde watchdog: %s: arm stopped", why)
        self.on_watchdog(why)
        return True

    def _watchdog_violation(self, script: ControlScript, now_s: float) -> str | None:
        """The first armed watchdog with action "stop" whose input is overdue ("ignore" ones are only logged)."""
        for watchdog in script.watchdogs.values():
            why = watchdog.violation(self.registers.input_updated_s.get(watchdog.variable), now_s)
            if why is None:
                continue
            if self.inputs_in_flight():
                return None  # a package arrived and waits for this process's RTDE thread: not the client's silence
            if watchdog.action == "stop":
                return why
            if watchdog.variable not in self._ignored_violations:
                self._ignored_violations.add(watchdog.variable)
                log.info("rtde watchdog (action 'ignore'): %s", why)
        return None

    def _motion_time_scale(self) -> float:
        """The speed slider scales a controller's motions in time (moves and speeds; a servo follows its
        client's targets as they come)."""
        if isinstance(self.arm.motion, ServoMove):
            return 1.0
        return self.registers.io.speed_fraction

    def _take_ingredients(self, target: np.ndarray) -> _StateIngredients:
        qdd = (self.arm.qd - self._prev_qd) / max(self._since_snapshot_s, 1e-6)
        self._since_snapshot_s = 0.0
        self._prev_qd = self.arm.qd.copy()
        return _StateIngredients(
            time_s=self._time_s,
            q_actual=self._q_actual.copy(),
            qd_actual=self._qd_actual.copy(),
            target=np.array(target, dtype=float),
            qd_target=self.arm.qd.copy(),
            qdd_target=qdd,
            tcp=self.arm.tcp.copy(),
            protective_stop=self.protective_stop,
            program_running=self.script is not None and self.script.running,
            io=self._io_snapshot(),
        )

    def _io_snapshot(self) -> IoSnapshot:
        with self.registers.lock:
            return self.registers.io.snapshot()

    @property
    def steady(self) -> bool:
        return not self.arm.busy and float(np.max(np.abs(self._qd_actual))) < 1e-3
