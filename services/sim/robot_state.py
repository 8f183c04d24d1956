"""The state the simulated controller reports over RTDE, one snapshot per control cycle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from services.sim.controller_io import IoSnapshot

ZERO6 = (0.0,) * 6

# UR constants (RTDE guide)
ROBOT_MODE_RUNNING = 7
SAFETY_MODE_NORMAL = 1
SAFETY_MODE_PROTECTIVE_STOP = 3
RUNTIME_STOPPED = 1
RUNTIME_PLAYING = 2
SAFETY_BIT_NORMAL = 1 << 0
SAFETY_BIT_PROTECTIVE_STOPPED = 1 << 2
ROBOT_BIT_POWER_ON = 1 << 0
ROBOT_BIT_PROGRAM_RUNNING = 1 << 1
JOINT_MODE_RUNNING = 253


@dataclass(frozen=True)
class RobotState:
    timestamp_s: float = 0.0
    actual_q: tuple[float, ...] = ZERO6
    actual_qd: tuple[float, ...] = ZERO6
    target_q: tuple[float, ...] = ZERO6
    target_qd: tuple[float, ...] = ZERO6
    target_qdd: tuple[float, ...] = ZERO6
    actual_tcp_pose: tuple[float, ...] = ZERO6
    target_tcp_pose: tuple[float, ...] = ZERO6
    actual_tcp_speed: tuple[float, ...] = ZERO6
    target_tcp_speed: tuple[float, ...] = ZERO6
    tcp_offset: tuple[float, ...] = ZERO6
    protective_stop: bool = False
    program_running: bool = False
    io: IoSnapshot = field(default_factory=IoSnapshot)  # outputs, speed slider and input bits as RTDE clients set them
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def safety_mode(self) -> int:
        return SAFETY_MODE_PROTECTIVE_STOP if self.protective_stop else SAFETY_MODE_NORMAL

    @property
    def safety_status_bits(self) -> int:
        return SAFETY_BIT_PROTECTIVE_STOPPED if self.protective_stop else SAFETY_BIT_NORMAL

    @property
    def runtime_state(self) -> int:
        return RUNTIME_PLAYING if self.program_running else RUNTIME_STOPPED

    @property
    def robot_status_bits(self) -> int:
        return ROBOT_BIT_POWER_ON | (ROBOT_BIT_PROGRAM_RUNNING if self.program_running else 0)


_CONSTANT_OUTPUTS: dict[str, object] = {
    "robot_mode": ROBOT_MODE_RUNNING,
    "joint_mode": (JOINT_MODE_RUNNING,) * 6,
    "joint_temperatures": (30.0,) * 6,
    "actual_main_voltage": 48.0,
    "actual_robot_voltage": 48.0,
    "actual_joint_voltage": (48.0,) * 6,
    "actual_tool_accelerometer": (0.0, 0.0, -9.81),
    "actual_execution_time": 0.3,
}
_STATE_OUTPUTS: dict[str, Callable[[RobotState], object]] = {
    "timestamp": lambda s: s.timestamp_s,
    "target_q": lambda s: s.target_q,
    "target_qd": lambda s: s.target_qd,
    "target_qdd": lambda s: s.target_qdd,
    "actual_q": lambda s: s.actual_q,
    "actual_qd": lambda s: s.actual_qd,
    "actual_TCP_pose": lambda s: s.actual_tcp_pose,
    "target_TCP_pose": lambda s: s.target_tcp_pose,
    "actual_TCP_speed": lambda s: s.actual_tcp_speed,
    "target_TCP_speed": lambda s: s.target_tcp_speed,
    "tcp_offset": lambda s: s.tcp_offset,
    "safety_mode": lambda s: s.safety_mode,
    "safety_status": lambda s: s.safety_mode,
    "runtime_state": lambda s: s.runtime_state,
    "robot_status_bits": lambda s: s.robot_status_bits,
    "safety_status_bits": lambda s: s.safety_status_bits,
    "speed_scaling": lambda s: s.io.speed_fraction,  # the slider; the sim has no safety scaling below it
    "target_speed_fraction": lambda s: s.io.speed_fraction,
    "actual_digital_output_bits": lambda s: s.io.digital_output_bits,
    "standard_analog_output0": lambda s: s.io.standard_analog_output[0],
    "standard_analog_output1": lambda s: s.io.standard_analog_output[1],
    "analog_io_types": lambda s: s.io.analog_io_types,
    "input_bit_registers0_to_31": lambda s: s.io.input_bits & 0xFFFFFFFF,
    "input_bit_registers32_to_63": lambda s: s.io.input_bits >> 32,
}


def output_getter(name: str, zero: object) -> Callable[[RobotState], object]:
    """How to read one non-register output field from a state snapshot (fields a simulated controller has
    no value for read as `zero`). Resolved once per recipe, not per packet."""
    if name in _STATE_OUTPUTS:
        return _STATE_OUTPUTS[name]
    if name in _CONSTANT_OUTPUTS:
        value = _CONSTANT_OUTPUTS[name]
        return lambda s: value
    return lambda s: zero
