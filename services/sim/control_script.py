"""The ur_rtde control script (`rtde_control.script`) as the simulated controller runs it: one pass of its main
loop per control cycle, speaking the register protocol, driving the ArmController. Pure logic (no sockets)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.motion import (
    ArmController,
    JointMove,
    LinearMove,
    MotionFault,
    PathMove,
    ServoMove,
    SpeedMove,
)
from services.sim.registers import RegisterStore
from services.sim.script_upload import ScriptProgram

log = logging.getLogger("pushlab.sim.script")

STOP_SCRIPT = 255
_UR_IK_LIMIT_RAD = 2 * np.pi
#: URScript servoj: lookahead_time 0.03-0.2 s, gain 100-2000
SERVO_LOOKAHEAD_RANGE_S = (0.03, 0.2)
SERVO_GAIN_RANGE = (100.0, 2000.0)


@dataclass(frozen=True)
class Arg:
    """Input double registers a command reads: `count` values from `first`, finite, and if `positive` > 0; or
    within `within` (inclusive)."""

    name: str
    first: int
    count: int = 1
    positive: bool = False
    within: tuple[float, float] | None = None


def _vec(name: str, first: int = 0) -> Arg:
    return Arg(name, first, 6)


def _pos(name: str, first: int) -> Arg:
    return Arg(name, first, positive=True)


@dataclass(frozen=True)
class Command:
    """One command id of the ur_rtde control script: what it is, its handler, how the handshake goes for it."""

    name: str
    handler: str  # method of ControlScript
    realtime: bool = False  # processed every cycle with no ready/done handshake (servo, speed, ...)
    motion: bool = False  # refused (done, no motion) in a protective stop
    signals_done: bool = False  # the handler signals done itself (motions: when they end; async: at once)
    args: tuple[Arg, ...] = ()


_SERVO_ARGS = (
    Arg("lookahead_time", 9, within=SERVO_LOOKAHEAD_RANGE_S),
    Arg("gain", 10, within=SERVO_GAIN_RANGE),
)


def _motion(name: str, handler: str, target: str) -> Command:
    """moveJ/moveL and their IK/FK forms: a 6-vector target, speed (double 6) and acceleration (double 7)."""
    return Command(
        name, handler, motion=True, signals_done=True, args=(_vec(target), _pos("speed", 6), _pos("acceleration", 7))
    )


#: every command the simulated controller knows, by the id ur_rtde writes to input_int_register_0
COMMANDS: dict[int, Command] = {
    1: _motion("moveJ", "_move_j", "q"),
    2: _motion("moveJ_IK", "_move_j_ik", "pose"),
    3: _motion("moveL", "_move_l", "pose"),
    4: _motion("moveL_FK", "_move_l_fk", "q"),
    45: Command("movePath", "_move_path", motion=True, signals_done=True),
    9: Command("speedJ", "_speed_j", realtime=True, args=(_vec("qd"), _pos("acceleration", 6), Arg("time", 7))),
    10: Command("speedL", "_speed_l", realtime=True, args=(_vec("xd"), _pos("acceleration", 6), Arg("time", 7))),
    11: Command("servoJ", "_servo_j", realtime=True, args=(_vec("q"), *_SERVO_ARGS)),
    24: Command("servoL", "_servo_l", realtime=True, args=(_vec("pose"), *_SERVO_ARGS)),
    15: Command("speedStop", "_speed_stop", args=(_pos("acceleration", 0),)),
    16: Command("servoStop", "_servo_stop", args=(_pos("acceleration", 0),)),
    33: Command("stopL", "_stop_l", signals_done=True, args=(_pos("deceleration", 0),)),
    34: Command("stopJ", "_stop_j", signals_done=True, args=(_pos("deceleration", 0),)),
    29: Command("setTcp", "_set_tcp", args=(_vec("tcp_offset"),)),
    40: Command("getTCPOffset", "_get_tcp_offset"),
    43: Command("getForwardKinematics()", "_fk_default"),
    44: Command("getForwardKinematics(q, tcp)", "_fk_args", args=(_vec("q"),)),
    58: Command("getActualToolFlangePose", "_flange_pose", realtime=True),
    46: Command("getInverseKinematics(x)", "_ik_default", args=(_vec("x"),)),
    30: Command(
        "getInverseKinematics(x, qnear, ...)",
        "_ik_args",
        args=(_vec("x"), _vec("qnear", 6), Arg("max_position_error", 12), Arg("max_orientation_error", 13)),
    ),
    60: Command("getInverseKinematicsHasSolution(x)", "_ik_has_solution_default"),
    61: Command("getInverseKinematicsHasSolution(x, qnear, ...)", "_ik_has_solution_args"),
    36: Command("isPoseWithinSafetyLimits", "_pose_within_limits"),
    37: Command("isJointsWithinSafetyLimits", "_joints_within_limits"),
    38: Command("getJointTorques", "_joint_torques", realtime=True),
    39: Command("poseTrans", "_pose_trans", args=(_vec("p_from"), _vec("p_from_to", 6))),
    47: Command("isSteady", "_is_steady"),
    17: Command("setPayload", "_accepted"),  # position-controlled arm: accepted, no effect
    35: Command("setWatchdog", "_accepted"),  # accepted, not enforced
    99: Command("kickWatchdog", "_accepted"),
}
#: real-time commands the simulated controller does not model (force mode, jog, ...): no handshake, no effect
UNMODELLED_REALTIME = {6, 25, 26, 27, 66, 67, 68, 69, 70, 71}


class CommandRefused(MotionFault):
    """A command's arguments are out of range: a real controller stops the program with a runtime error."""


@dataclass
class AsyncProgress:
    """The async progress word of output_int_register 2 (bits: 15 running, 0-14 progress, 16-23 write counter,
    24-30 operation id), written exactly as the real script does."""

    write_count: int = 0
    op_id: int = 0

    def word(self, value: int) -> int:
        self.write_count = (self.write_count + 1) % 128
        if value == 0:
            self.op_id = (self.op_id + 1) % 128
        reg = self.write_count * 65536 + self.op_id * 16777216
        if value >= 0:
            reg += min(value, 32767) + 32768
        return reg


@dataclass
class ControlScript:
    program: ScriptProgram
    regs: RegisterStore
    arm: ArmController
    actual_q: Callable[[], np.ndarray]
    protective_stopped: Callable[[], bool]
    on_message: Callable[[str], None] = lambda text: None
    running: bool = True
    executing: bool = False
    blocking: object | None = None  # the motion a synchronous command waits on
    async_motion: object | None = None
    progress: AsyncProgress = field(default_factory=AsyncProgress)
    _last_progress: int = -1

    def __post_init__(self) -> None:
        self._write_progress(-1)  # reset_async_progress()
        self._out_int(0, 1)  # signal_ready()

    # --- register helpers ---------------------------------------------------------------------------
    def _in_int(self, i: int) -> int:
        return int(self.regs.input_int[i + self.program.int_offset])

    def _in_doubles(self, start: int, n: int) -> np.ndarray:
        o = start + self.program.float_offset
        return np.array(self.regs.input_double[o : o + n], dtype=float)

    def _in_double(self, i: int) -> float:
        return float(self.regs.input_double[i + self.program.float_offset])

    def _out_int(self, i: int, value: int) -> None:
        j = i + self.program.int_offset
        if self.regs.output_int[j] != int(value):
            self.regs.output_int[j] = int(value)
            self._outputs_changed = True

    def _out_doubles(self, values: np.ndarray) -> None:
        o = self.program.float_offset
        new = [float(v) for v in values]
        if self.regs.output_double[o : o + 6] != new:
            self.regs.output_double[o : o + 6] = new
            self._outputs_changed = True

    def _write_progress(self, value: int) -> None:
        self._out_int(2, self.progress.word(value))

    # --- one control cycle ----------------------------------------------------------------------------
    def cycle(self) -> None:
        """Run one pass of the script's main loop; call once per control period, after the arm stepped. A pass
        that changed an output register has the RTDE streams send now."""
        if not self.running:
            return
        self._outputs_changed = False
        self._cycle()
        if self._outputs_changed:
            self.regs.note_outputs()

    def _cycle(self) -> None:
        with self.regs.lock:
            try:
                self._track_async()
                if self.blocking is not None:
                    if self.protective_stopped():
                        self.blocking = None  # the move is aborted, not done: the client sees the safety bits
                        return
                    if self._motion_finished(self.blocking):
                        self.blocking = None
                        self._out_int(0, 2)  # signal_done_with_cmd()
                    return
                cmd = self._in_int(0)
                command = COMMANDS.get(cmd)
                if cmd in UNMODELLED_REALTIME or (command is not None and command.realtime):
                    self._process(cmd)
                    self._out_int(0, 1)
                elif cmd == 0:
                    self.executing = False
                    self._out_int(0, 1)
                elif not self.executing:
                    self.executing = True
                    self._process(cmd)
            except MotionFault as exc:
                self._fault(str(exc))

    def _fault(self, why: str) -> None:
        """What a real controller does on a runtime error in the program: it stops the program."""
        log.warning("control script stopped: %s", why)
        self.on_message(f"runtime error: {why}")
        self.arm.halt(self.actual_q())
        self.running = False

    def _motion_finished(self, motion: object) -> bool:
        return self.arm.motion is not motion

    def _track_async(self) -> None:
        if self.async_motion is None:
            return
        if self._motion_finished(self.async_motion):
            self.async_motion = None
            self._write_progress(-1)
            self._last_progress = -1
        elif isinstance(self.async_motion, PathMove) and self.async_motion.progress != self._last_progress:
            self._last_progress = self.async_motion.progress
            self._write_progress(self._last_progress)

    def _start(self, motion: object, asynchronous: bool) -> None:
        self._stop_async_move()
        self.arm.start(motion)  # type: ignore[arg-type]
        if asynchronous:
            self.async_motion = motion
            self._last_progress = 0
            self._write_progress(0)
            self._out_int(0, 2)
        else:
            self.blocking = motion

    def _stop_async_move(self) -> None:
        if self.async_motion is not None:
            self.async_motion = None
            self._write_progress(-1)

    # --- commands ---------------------------------------------------------------------------------
    def _process(self, cmd: int) -> None:
        if cmd == STOP_SCRIPT:
            self.on_message("Received stop script!")
            self.running = False
            return
        command = COMMANDS.get(cmd)
        if command is None:
            if cmd not in UNMODELLED_REALTIME:
                self.on_message(f"command {cmd} is not supported by the simulated controller")
                self._out_int(0, 2)
            return
        if command.motion and self.protective_stopped():
            self._out_int(0, 2)  # the client sees the safety bits and reports failure itself
            return
        self._check_args(command)
        getattr(self, command.handler)()
        if not command.realtime and not command.signals_done:
            self._out_int(0, 2)

    def _check_args(self, command: Command) -> None:
        for arg in command.args:
            values = self._in_doubles(arg.first, arg.count)
            shown = values.tolist() if arg.count > 1 else float(values[0])
            if not np.all(np.isfinite(values)):
                raise CommandRefused(f"{command.name}: {arg.name} is not finite ({shown})")
            if arg.positive and not np.all(values > 0):
                raise CommandRefused(f"{command.name}: {arg.name} must be > 0, got {shown}")
            if arg.within is not None and not np.all((values >= arg.within[0]) & (values <= arg.within[1])):
                raise CommandRefused(f"{command.name}: {arg.name} must be in {list(arg.within)}, got {shown}")
        if command.name in ("moveJ", "moveL_FK") and np.any(np.abs(self._in_doubles(0, 6)) > self.arm.limit_rad):
            raise CommandRefused(f"{command.name}: joint target beyond the +-{self.arm.limit_rad:.4f} rad limit")

    def _move_args(self) -> tuple[np.ndarray, float, float, bool]:
        return self._in_doubles(0, 6), self._in_double(6), self._in_double(7), self._in_int(1) == 1

    def _move_j(self) -> None:
        q, v, a, is_async = self._move_args()
        self._start(JointMove(self.arm.q, q, v, a), is_async)

    def _move_j_ik(self) -> None:
        pose, v, a, is_async = self._move_args()
        q = self._ik(pose, self.arm.q)
        self._start(JointMove(self.arm.q, q, v, a), is_async)

    def _move_l(self) -> None:
        pose, v, a, is_async = self._move_args()
        self._start(LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, v, a, self.arm.limit_rad), is_async)

    def _move_l_fk(self) -> None:
        q, v, a, is_async = self._move_args()
        pose = self.arm.tcp_pose(q)
        self._start(LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, v, a, self.arm.limit_rad), is_async)

    def _move_path(self) -> None:
        for entry in self.program.path:
            values = np.array([*entry.target, entry.speed, entry.accel])
            if not np.all(np.isfinite(values)) or entry.speed <= 0 or entry.accel <= 0:
                raise CommandRefused(
                    f"movePath: waypoint {entry.kind}({list(entry.target)}, a={entry.accel}, "
                    f"v={entry.speed}) has a non-finite target or a speed/acceleration <= 0"
                )
        self._start(PathMove(self.arm, self.program.path), self._in_int(1) == 1)

    def _speed(self, cartesian: bool) -> None:
        velocity, accel = self._in_doubles(0, 6), self._in_double(6)
        if isinstance(self.arm.motion, SpeedMove) and self.arm.motion.cartesian == cartesian:
            self.arm.motion.update(velocity, accel)
        else:
            self._stop_async_move()
            self.arm.start(SpeedMove(self.arm, velocity, accel, cartesian))

    def _speed_j(self) -> None:
        self._speed(cartesian=False)

    def _speed_l(self) -> None:
        self._speed(cartesian=True)

    def _servo(self, q: np.ndarray) -> None:
        lookahead = self._in_double(9)
        if isinstance(self.arm.motion, ServoMove):
            self.arm.motion.update(q, lookahead)
        else:
            self._stop_async_move()
            self.arm.start(ServoMove(q, lookahead))

    def _servo_j(self) -> None:
        self._servo(self._in_doubles(0, 6))

    def _servo_l(self) -> None:
        self._servo(self._ik(self._in_doubles(0, 6), self.arm.q))

    def _speed_stop(self) -> None:
        if isinstance(self.arm.motion, SpeedMove):
            self.arm.motion.stop(self._in_double(0), self.arm.motion.cartesian)

    def _servo_stop(self) -> None:
        if isinstance(self.arm.motion, ServoMove):
            self.arm.motion.stop(self._in_double(0), False)

    def _stop(self, cartesian: bool) -> None:
        decel, is_async = self._in_double(0), self._in_int(1) == 1
        motion = self.arm.motion
        self._stop_async_move()
        self.arm.stop(decel, cartesian)
        if motion is None:
            self._out_int(0, 2)
            return
        if is_async:
            self.async_motion = motion
            self._write_progress(0)
            self._out_int(0, 2)
        else:
            self.blocking = motion

    def _stop_l(self) -> None:
        self._stop(cartesian=True)

    def _stop_j(self) -> None:
        self._stop(cartesian=False)

    def _set_tcp(self) -> None:
        self.arm.tcp = self._in_doubles(0, 6)

    def _get_tcp_offset(self) -> None:
        self._out_doubles(self.arm.tcp)

    def _fk_default(self) -> None:
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q(), self.arm.tcp)))

    def _fk_args(self) -> None:
        """ur_rtde 1.6.5 sends q alone (recipe 6) when the TCP argument is empty or all zero, and q with the TCP
        (recipe 12) otherwise; the script reads the TCP from registers 6-11 either way, so after a q-only package
        they hold stale values (a real controller would compute with those). The simulated controller answers what
        the client means: the TCP offset that came with q, else the active TCP."""
        q = self._in_doubles(0, 6)
        tcp = self._in_doubles(6, 6) if self._sent_with_command(6, 6) else self.arm.tcp
        if not np.all(np.isfinite(tcp)):
            raise CommandRefused(f"getForwardKinematics: tcp_offset is not finite ({tcp.tolist()})")
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, q, tcp)))

    def _flange_pose(self) -> None:
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q())))

    def _ik_default(self) -> None:
        self._out_doubles(self._ik(self._in_doubles(0, 6), self.actual_q()))

    def _ik_args(self) -> None:
        self._out_doubles(self._ik(self._in_doubles(0, 6), self._in_doubles(6, 6)))

    def _ik_has_solution_default(self) -> None:
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self.actual_q()) is not None))

    def _ik_has_solution_args(self) -> None:
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self._in_doubles(6, 6)) is not None))

    def _pose_within_limits(self) -> None:
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self.actual_q()) is not None))

    def _joints_within_limits(self) -> None:
        q = self._in_doubles(0, 6)
        self._out_int(1, int(bool(np.all(np.isfinite(q)) and np.all(np.abs(q) <= self.arm.limit_rad))))

    def _joint_torques(self) -> None:  # position-controlled: report zero external torque
        self._out_doubles(np.zeros(6))

    def _pose_trans(self) -> None:
        p_from, p_from_to = self._in_doubles(0, 6), self._in_doubles(6, 6)
        self._out_doubles(kin.matrix_to_pose(kin.pose_to_matrix(p_from) @ kin.pose_to_matrix(p_from_to)))

    def _is_steady(self) -> None:
        self._out_int(1, int(not self.arm.busy))

    def _accepted(self) -> None:
        pass

    def _sent_with_command(self, first: int, count: int) -> bool:
        """Whether the data package that carried this command also wrote these input double registers."""
        written = self.regs.command_doubles.get(self.program.int_offset)
        if written is None:  # registers written directly (no RTDE package): take them as sent
            return True
        o = self.program.float_offset
        return all(first + o + i in written for i in range(count))

    def _ik_or_none(self, pose: np.ndarray, near: np.ndarray) -> np.ndarray | None:
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(near))):
            return None
        return kin.inverse_near(self.arm.dh, kin.pose_to_matrix(pose), near, self.arm.tcp, _UR_IK_LIMIT_RAD)

    def _ik(self, pose: np.ndarray, near: np.ndarray) -> np.ndarray:
        q = self._ik_or_none(pose, near)
        if q is None:
            raise MotionFault(f"inverse kinematics failed for pose {np.round(pose, 4).tolist()}")
        return q
