"""The sim's RTDE watchdog stops the program it tripped on once the arm is at rest, and only that one: a program
uploaded while the arm was still stopping (the next client's) runs (seen under load: the next client's script was
stopped and its first moveJ failed)."""

from __future__ import annotations

import time

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.controller import SimController
from services.sim.script_upload import ScriptProgram

HOME = np.array([1.57, -1.9, 1.9, -1.57, -1.57, 0.0])
PERIOD_S = 0.008


def _cycles(ctl: SimController, n: int, fed: bool = True) -> None:
    for _ in range(n):
        if fed:
            ctl.registers.last_input_s = time.monotonic()
        ctl.cycle(PERIOD_S, ctl.arm.q.copy(), ctl.arm.qd.copy())


def _speeding() -> SimController:
    """A controller whose program runs a speedJ of wrist 3 at 0.4 rad/s, its client then silent."""
    ctl = SimController(kin.UR5, HOME.copy(), watchdog_timeout_s=0.2)
    ctl.load_program(ScriptProgram("rtde_control"))
    _cycles(ctl, 2)
    regs = ctl.registers
    with regs.lock:
        regs.input_int[0] = 9  # speedJ: qd (doubles 0-5), acceleration (6), time (7)
        regs.input_double[:8] = [0, 0, 0, 0, 0, 0.4, 2.0, PERIOD_S]
        regs.command_doubles[0] = frozenset(range(8))
    _cycles(ctl, 40)
    assert ctl.arm.busy and ctl.watchdog_stops == 0
    ctl.registers.last_input_s = time.monotonic() - 1.0  # the client silent for a second: the watchdog trips
    _cycles(ctl, 1, fed=False)
    assert ctl.watchdog_stops == 1 and ctl.arm.busy  # decelerating
    return ctl


def test_the_tripped_program_is_stopped_once_the_arm_is_at_rest():
    ctl = _speeding()
    _cycles(ctl, 100, fed=False)
    assert not ctl.arm.busy and ctl.script is not None and not ctl.script.running


def test_a_program_uploaded_while_the_arm_stops_runs_and_is_not_stopped():
    ctl = _speeding()
    tripped = ctl.script
    with ctl.registers.lock:
        ctl.registers.input_int[0] = 0  # the next client clears the command register, then uploads
    ctl.load_program(ScriptProgram("rtde_control"))
    _cycles(ctl, 100)
    assert ctl.script is not tripped and ctl.script is not None and ctl.script.running
    assert not ctl.arm.busy and ctl.watchdog_stops == 1
