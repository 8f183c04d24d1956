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

#: commands the script processes every cycle without the ready/done handshake
REALTIME_COMMANDS = {6, 9, 10, 11, 24, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71}
STOP_SCRIPT = 255
_UR_IK_LIMIT_RAD = 2 * np.pi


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
        self.regs.output_int[i + self.program.int_offset] = int(value)

    def _out_doubles(self, values: np.ndarray) -> None:
        o = self.program.float_offset
        self.regs.output_double[o : o + 6] = [float(v) for v in values]

    def _write_progress(self, value: int) -> None:
        self._out_int(2, self.progress.word(value))

    # --- one control cycle ----------------------------------------------------------------------------
    def cycle(self) -> None:
        """Run one pass of the script's main loop; call once per control period, after the arm stepped."""
        if not self.running:
            return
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
                if cmd in REALTIME_COMMANDS:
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
        motion_cmd = cmd in (1, 2, 3, 4, 45)
        if motion_cmd and self.protective_stopped():
            self._out_int(0, 2)  # the client sees the safety bits and reports failure itself
            return
        handler = getattr(self, f"_cmd_{cmd}", None)
        if handler is None:
            self.on_message(f"command {cmd} is not supported by the simulated controller")
        else:
            handler()
        if cmd not in REALTIME_COMMANDS and self.blocking is None and cmd not in (1, 2, 3, 4, 45, 33, 34):
            self._out_int(0, 2)

    def _move_args(self) -> tuple[np.ndarray, float, float, bool]:
        return self._in_doubles(0, 6), self._in_double(6), self._in_double(7), self._in_int(1) == 1

    def _cmd_1(self) -> None:  # moveJ
        q, v, a, is_async = self._move_args()
        self._start(JointMove(self.arm.q, q, v, a), is_async)

    def _cmd_2(self) -> None:  # moveJ_IK
        pose, v, a, is_async = self._move_args()
        q = self._ik(pose, self.arm.q)
        self._start(JointMove(self.arm.q, q, v, a), is_async)

    def _cmd_3(self) -> None:  # moveL
        pose, v, a, is_async = self._move_args()
        self._start(LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, v, a, self.arm.limit_rad), is_async)

    def _cmd_4(self) -> None:  # moveL_FK
        q, v, a, is_async = self._move_args()
        pose = self.arm.tcp_pose(q)
        self._start(LinearMove(self.arm.dh, self.arm.tcp, self.arm.q, pose, v, a, self.arm.limit_rad), is_async)

    def _cmd_45(self) -> None:  # move path
        self._start(PathMove(self.arm, self.program.path), self._in_int(1) == 1)

    def _speed(self, cartesian: bool) -> None:
        velocity, accel = self._in_doubles(0, 6), self._in_double(6)
        if isinstance(self.arm.motion, SpeedMove) and self.arm.motion.cartesian == cartesian:
            self.arm.motion.update(velocity, accel)
        else:
            self._stop_async_move()
            self.arm.start(SpeedMove(self.arm, velocity, accel, cartesian))

    def _cmd_9(self) -> None:  # speedJ
        self._speed(cartesian=False)

    def _cmd_10(self) -> None:  # speedL
        self._speed(cartesian=True)

    def _servo(self, q: np.ndarray) -> None:
        lookahead = self._in_double(9)
        if isinstance(self.arm.motion, ServoMove):
            self.arm.motion.update(q, lookahead)
        else:
            self._stop_async_move()
            self.arm.start(ServoMove(q, lookahead))

    def _cmd_11(self) -> None:  # servoJ
        self._servo(self._in_doubles(0, 6))

    def _cmd_24(self) -> None:  # servoL
        self._servo(self._ik(self._in_doubles(0, 6), self.arm.q))

    def _cmd_15(self) -> None:  # speedStop
        if isinstance(self.arm.motion, SpeedMove):
            self.arm.motion.stop(self._in_double(0), self.arm.motion.cartesian)

    def _cmd_16(self) -> None:  # servoStop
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

    def _cmd_33(self) -> None:  # stopL
        self._stop(cartesian=True)

    def _cmd_34(self) -> None:  # stopJ
        self._stop(cartesian=False)

    def _cmd_29(self) -> None:  # setTcp
        self.arm.tcp = self._in_doubles(0, 6)

    def _cmd_40(self) -> None:  # getTCPOffset
        self._out_doubles(self.arm.tcp)

    def _cmd_43(self) -> None:  # getForwardKinematics()
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q(), self.arm.tcp)))

    def _cmd_44(self) -> None:  # getForwardKinematics(q, tcp)
        q, tcp = self._in_doubles(0, 6), self._in_doubles(6, 6)
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, q, tcp)))

    def _cmd_58(self) -> None:  # getActualToolFlangePose
        self._out_doubles(kin.matrix_to_pose(kin.forward(self.arm.dh, self.actual_q())))

    def _cmd_46(self) -> None:  # getInverseKinematics(x)
        self._out_doubles(self._ik(self._in_doubles(0, 6), self.actual_q()))

    def _cmd_30(self) -> None:  # getInverseKinematics(x, qnear, ...)
        self._out_doubles(self._ik(self._in_doubles(0, 6), self._in_doubles(6, 6)))

    def _cmd_60(self) -> None:  # getInverseKinematicsHasSolution(x)
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self.actual_q()) is not None))

    def _cmd_61(self) -> None:  # getInverseKinematicsHasSolution(x, qnear, ...)
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self._in_doubles(6, 6)) is not None))

    def _cmd_36(self) -> None:  # isPoseWithinSafetyLimits
        self._out_int(1, int(self._ik_or_none(self._in_doubles(0, 6), self.actual_q()) is not None))

    def _cmd_37(self) -> None:  # isJointsWithinSafetyLimits
        self._out_int(1, int(bool(np.all(np.abs(self._in_doubles(0, 6)) <= self.arm.limit_rad))))

    def _cmd_38(self) -> None:  # getJointTorques: position-controlled, report zero external torque
        self._out_doubles(np.zeros(6))

    def _cmd_39(self) -> None:  # poseTrans
        p_from, p_from_to = self._in_doubles(0, 6), self._in_doubles(6, 6)
        self._out_doubles(kin.matrix_to_pose(kin.pose_to_matrix(p_from) @ kin.pose_to_matrix(p_from_to)))

    def _cmd_47(self) -> None:  # isSteady
        self._out_int(1, int(not self.arm.busy))

    def _cmd_17(self) -> None:  # setPayload: accepted; the simulated arm is position controlled
        pass

    def _cmd_35(self) -> None:  # setWatchdog: accepted, not enforced
        pass

    def _cmd_99(self) -> None:  # kickWatchdog
        pass

    def _ik_or_none(self, pose: np.ndarray, near: np.ndarray) -> np.ndarray | None:
        return kin.inverse_near(self.arm.dh, kin.pose_to_matrix(pose), near, self.arm.tcp, _UR_IK_LIMIT_RAD)

    def _ik(self, pose: np.ndarray, near: np.ndarray) -> np.ndarray:
        q = self._ik_or_none(pose, near)
        if q is None:
            raise MotionFault(f"inverse kinematics failed for pose {np.round(pose, 4).tolist()}")
        return q
