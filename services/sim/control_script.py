"""The ur_rtde control script (`rtde_control.script`) as the simulated controller runs it: one pass of its main
loop per control cycle, speaking the register protocol, driving the ArmController. Pure logic (no sockets)."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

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
from services.sim.rtde_watchdog import RtdeWatchdog
from services.sim.script_queries import ScriptQueries, ik
from services.sim.script_registers import CommandRefused, ScriptRegisters
from services.sim.script_upload import ScriptProgram

log = logging.getLogger("pushlab.sim.script")

STOP_SCRIPT = 255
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
    handler: str  # method of ControlScript, or of ScriptQueries when `query`
    realtime: bool = False  # processed every cycle with no ready/done handshake (servo, speed, ...)
    motion: bool = False  # refused (done, no motion) in a protective stop
    signals_done: bool = False  # the handler signals done itself (motions: when they end; async: at once)
    args: tuple[Arg, ...] = ()
    query: bool = False  # answered from the arm's model, no motion (ScriptQueries)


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
    29: Command("setTcp", "set_tcp", args=(_vec("tcp_offset"),), query=True),
    40: Command("getTCPOffset", "get_tcp_offset", query=True),
    43: Command("getForwardKinematics()", "fk_default", query=True),
    44: Command("getForwardKinematics(q, tcp)", "fk_args", args=(_vec("q"),), query=True),
    58: Command("getActualToolFlangePose", "flange_pose", realtime=True, query=True),
    46: Command("getInverseKinematics(x)", "ik_default", args=(_vec("x"),), query=True),
    30: Command(
        "getInverseKinematics(x, qnear, ...)",
        "ik_args",
        args=(_vec("x"), _vec("qnear", 6), Arg("max_position_error", 12), Arg("max_orientation_error", 13)),
        query=True,
    ),
    60: Command("getInverseKinematicsHasSolution(x)", "ik_has_solution_default", query=True),
    61: Command("getInverseKinematicsHasSolution(x, qnear, ...)", "ik_has_solution_args", query=True),
    36: Command("isPoseWithinSafetyLimits", "pose_within_limits", query=True),
    37: Command("isJointsWithinSafetyLimits", "joints_within_limits", query=True),
    38: Command("getJointTorques", "joint_torques", realtime=True, query=True),
    39: Command("poseTrans", "pose_trans", args=(_vec("p_from"), _vec("p_from_to", 6)), query=True),
    47: Command("isSteady", "is_steady", query=True),
    17: Command("setPayload", "accepted", query=True),  # position-controlled arm: accepted, no effect
    65: Command("setTargetPayload", "accepted", query=True),
    59: Command("setGravity", "accepted", query=True),
    # rtde_set_watchdog(the command register, min_frequency, "stop"); ur_rtde's kickWatchdog writes 0 (no command)
    35: Command("setWatchdog", "_set_watchdog", args=(_pos("min_frequency", 0),)),
}
#: commands of ur_rtde's script the simulated controller cannot carry out: it refuses each as a UR refuses a
#: function it cannot run (a runtime error: the program stops, the client's call or its next one fails)
UNMODELLED: dict[int, str] = {
    6: "forceMode", 7: "forceModeStop", 8: "zeroFtSensor", 12: "servoC", 18: "teachMode", 19: "endTeachMode",
    20: "forceModeSetDamping", 21: "forceModeSetGainScaling", 25: "toolContact", 26: "getStepTime",
    27: "getActualJointPositionsHistory", 28: "getTargetWaypoint", 31: "triggerProtectiveStop", 41: "jogStart",
    42: "jogStop", 51: "moveUntilContact", 52: "freedriveMode", 53: "endFreedriveMode", 54: "getFreedriveStatus",
    55: "setExternalForceTorque", 56: "ftRtdeInputEnable", 57: "enableExternalFtSensor",
    62: "startContactDetection", 63: "stopContactDetection", 64: "readContactDetection", 66: "getMassMatrix",
    67: "getCoriolisAndCentrifugalTorques", 68: "getJacobian", 69: "getJacobianTimeDerivative",
    70: "getTargetJointAccelerations", 71: "directTorque",
}  # fmt: skip
#: the real-time ones among them (ur_rtde sends these without the handshake)
UNMODELLED_REALTIME = {6, 25, 26, 27, 66, 67, 68, 69, 70, 71}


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
    #: the program's RTDE watchdogs by input variable (rtde_set_watchdog); they end with the program
    watchdogs: dict[str, RtdeWatchdog] = field(default_factory=dict)
    clock: Callable[[], float] = time.monotonic
    _last_progress: int = -1

    def __post_init__(self) -> None:
        self.io = ScriptRegisters(self.program, self.regs)
        self.queries = ScriptQueries(self.io, self.arm, self.actual_q)
        self._write_progress(-1)  # reset_async_progress()
        self.io.out_int(0, 1)  # signal_ready()

    def _write_progress(self, value: int) -> None:
        self.io.out_int(2, self.progress.word(value))

    # --- one control cycle ----------------------------------------------------------------------------
    def cycle(self) -> None:
        """Run one pass of the script's main loop; call once per control period, after the arm stepped. A pass
        that changed an output register has the RTDE streams send now."""
        if not self.running:
            return
        self.io.changed = False
        self._cycle()
        if self.io.changed:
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
                        self.io.out_int(0, 2)  # signal_done_with_cmd()
                    return
                cmd = self.io.in_int(0)
                command = COMMANDS.get(cmd)
                if cmd in UNMODELLED_REALTIME or (command is not None and command.realtime):
                    self._process(cmd)
                    self.io.out_int(0, 1)
                elif cmd == 0:
                    self.executing = False
                    self.io.out_int(0, 1)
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
            self.io.out_int(0, 2)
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
        if cmd in UNMODELLED:
            raise CommandRefused(f"{UNMODELLED[cmd]} (command {cmd}) is not simulated: the program stops")
        command = COMMANDS.get(cmd)
        if command is None:  # no branch of the script matches: it signals done, nothing else
            self.on_message(f"command {cmd} is not a command of the ur_rtde control script")
            self.io.out_int(0, 2)
            return
        if command.motion and self.protective_stopped():
            self.io.out_int(0, 2)  # the client sees the safety bits and reports failure itself
            return
        self._check_args(command)
        getattr(self.queries if command.query else self, command.handler)()
        if not command.realtime and not command.signals_done:
            self.io.out_int(0, 2)

    def _check_args(self, command: Command) -> None:
        for arg in command.args:
            values = self.io.in_doubles(arg.first, arg.count)
            shown = values.tolist() if arg.count > 1 else float(values[0])
            if not np.all(np.isfinite(values)):
                raise CommandRefused(f"{command.name}: {arg.name} is not finite ({shown})")
            if arg.positive and not np.all(values > 0):
                raise CommandRefused(f"{command.name}: {arg.name} must be > 0, got {shown}")
            if arg.within is not None and not np.all((values >= arg.within[0]) & (values <= arg.within[1])):
                raise CommandRefused(f"{command.name}: {arg.name} must be in {list(arg.within)}, got {shown}")
        if command.name in ("moveJ", "moveL_FK") and np.any(np.abs(self.io.in_doubles(0, 6)) > self.arm.limit_rad):
            raise CommandRefused(f"{command.name}: joint target beyond the +-{self.arm.limit_rad:.4f} rad limit")

    def _move_args(self) -> tuple[np.ndarray, float, float, bool]:
        return self.io.in_doubles(0, 6), self.io.in_double(6), self.io.in_double(7), self.io.in_int(1) == 1

    def _move_j(self) -> None:
        q, v, a, is_async = self._move_args()
        self._start(JointMove(self.arm.q, q, v, a), is_async)

    def _move_j_ik(self) -> None:
        pose, v, a, is_async = self._move_args()
        q = ik(self.arm, pose, self.arm.q)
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
        self._start(PathMove(self.arm, self.program.path), self.io.in_int(1) == 1)

    def _speed(self, cartesian: bool) -> None:
        velocity, accel = self.io.in_doubles(0, 6), self.io.in_double(6)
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
        lookahead = self.io.in_double(9)
        if isinstance(self.arm.motion, ServoMove):
            self.arm.motion.update(q, lookahead)
        else:
            self._stop_async_move()
            self.arm.start(ServoMove(q, lookahead))

    def _servo_j(self) -> None:
        self._servo(self.io.in_doubles(0, 6))

    def _servo_l(self) -> None:
        self._servo(ik(self.arm, self.io.in_doubles(0, 6), self.arm.q))

    def _speed_stop(self) -> None:
        if isinstance(self.arm.motion, SpeedMove):
            self.arm.motion.stop(self.io.in_double(0), self.arm.motion.cartesian)

    def _servo_stop(self) -> None:
        if isinstance(self.arm.motion, ServoMove):
            self.arm.motion.stop(self.io.in_double(0), False)

    def _stop(self, cartesian: bool) -> None:
        decel, is_async = self.io.in_double(0), self.io.in_int(1) == 1
        motion = self.arm.motion
        self._stop_async_move()
        self.arm.stop(decel, cartesian)
        if motion is None:
            self.io.out_int(0, 2)
            return
        if is_async:
            self.async_motion = motion
            self._write_progress(0)
            self.io.out_int(0, 2)
        else:
            self.blocking = motion

    def _set_watchdog(self) -> None:
        """ur_rtde's script: `rtde_set_watchdog("input_int_register_0", min_frequency, "stop")` (register 24 with
        the upper register range); arming it again replaces it, as on a UR."""
        variable = f"input_int_register_{self.program.int_offset}"
        self.watchdogs[variable] = RtdeWatchdog(variable, self.io.in_double(0), "stop", self.clock())
        self.on_message(f"set_watchdog: {variable} at {self.io.in_double(0):g} Hz, action stop")

    def _stop_l(self) -> None:
        self._stop(cartesian=True)

    def _stop_j(self) -> None:
        self._stop(cartesian=False)
