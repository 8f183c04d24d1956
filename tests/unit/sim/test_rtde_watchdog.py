"""The sim's RTDE watchdog as a UR's: off unless the program arms it (ur_rtde's setWatchdog: the control script's
rtde_set_watchdog on the command register), fed by every package that carries that register, tripped when one is
overdue, gone with the program; the tripped program (and only it) stops once the arm is at rest (seen under load:
the next client's script was stopped and its first moveJ failed). The sim-only stop-on-disconnect option is off
unless configured."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from services.sim import ur_kinematics as kin
from services.sim.controller import SimController
from services.sim.rtde_watchdog import RtdeWatchdog
from services.sim.script_upload import ScriptProgram

HOME = np.array([1.57, -1.9, 1.9, -1.57, -1.57, 0.0])
PERIOD_S = 0.008
COMMAND_REGISTER = "input_int_register_0"


def _feed(ctl: SimController, *names: str, age_s: float = 0.0) -> None:
    """A data package carrying these input fields arrived `age_s` ago (what the RTDE server notes)."""
    for name in names:
        ctl.registers.input_updated_s[name] = time.monotonic() - age_s


def _cycles(ctl: SimController, n: int, fed: bool = True) -> None:
    for _ in range(n):
        if fed:
            _feed(ctl, COMMAND_REGISTER)
        ctl.cycle(PERIOD_S, ctl.arm.q.copy(), ctl.arm.qd.copy())


def _command(ctl: SimController, cmd: int, doubles: list[float]) -> None:
    """A non-real-time command as ur_rtde sends it: the command and its doubles, done, then the clear."""
    regs = ctl.registers
    with regs.lock:
        regs.input_int[0] = cmd
        regs.input_double[: len(doubles)] = doubles
        regs.command_doubles[0] = frozenset(range(len(doubles)))
    for _ in range(10):
        _cycles(ctl, 1)
        if regs.output_int[0] == 2:
            break
    with regs.lock:
        regs.input_int[0] = 0
    _cycles(ctl, 2)


def _controller(**options: bool) -> SimController:
    ctl = SimController(kin.UR5, HOME.copy(), **options)
    ctl.load_program(ScriptProgram("rtde_control"))
    _cycles(ctl, 2)
    return ctl


def _speeding(ctl: SimController) -> SimController:
    """Its program runs a speedJ of wrist 3 at 0.4 rad/s (a real-time command, sent each cycle)."""
    regs = ctl.registers
    with regs.lock:
        regs.input_int[0] = 9  # speedJ: qd (doubles 0-5), acceleration (6), time (7)
        regs.input_double[:8] = [0, 0, 0, 0, 0, 0.4, 2.0, PERIOD_S]
        regs.command_doubles[0] = frozenset(range(8))
    _cycles(ctl, 40)
    assert ctl.arm.busy and ctl.watchdog_stops == 0
    return ctl


def _armed_and_speeding(min_frequency_hz: float = 5.0) -> SimController:
    ctl = _controller()
    _command(ctl, 35, [min_frequency_hz])  # setWatchdog
    assert ctl.script is not None and COMMAND_REGISTER in ctl.script.watchdogs
    dog = ctl.script.watchdogs[COMMAND_REGISTER]  # armed a second ago: only the updates' ages count below
    ctl.script.watchdogs[COMMAND_REGISTER] = dataclasses.replace(dog, armed_at_s=dog.armed_at_s - 1.0)
    return _speeding(ctl)


def test_without_set_watchdog_a_silent_client_leaves_the_speed_running():
    ctl = _speeding(_controller())
    _feed(ctl, COMMAND_REGISTER, age_s=1.0)
    _cycles(ctl, 50, fed=False)  # 0.4 s more of silence
    assert ctl.watchdog_stops == 0 and ctl.arm.busy and ctl.script is not None and ctl.script.running


def test_an_armed_watchdog_fed_in_time_does_not_trip():
    ctl = _armed_and_speeding()
    _cycles(ctl, 60)  # 0.5 s, fed every cycle (kickWatchdog or the speedJ packages)
    assert ctl.watchdog_stops == 0 and ctl.arm.busy


def test_an_armed_watchdog_overdue_stops_the_arm_then_its_program_once_at_rest():
    ctl = _armed_and_speeding(5.0)
    _feed(ctl, COMMAND_REGISTER, age_s=0.21)  # one period (0.2 s) and a bit without an update
    _cycles(ctl, 1, fed=False)
    assert ctl.watchdog_stops == 1 and ctl.arm.busy  # decelerating
    assert "not updated for 0.2" in ctl.messages[-1] and "5 Hz" in ctl.messages[-1]
    _cycles(ctl, 100, fed=False)
    assert not ctl.arm.busy and ctl.script is not None and not ctl.script.running


def test_a_package_without_the_armed_register_does_not_feed_it():
    ctl = _armed_and_speeding(5.0)
    _feed(ctl, COMMAND_REGISTER, age_s=0.3)
    _feed(ctl, "standard_digital_output_mask", "standard_digital_output")  # an IO client's package
    _cycles(ctl, 1, fed=False)
    assert ctl.watchdog_stops == 1


def test_a_program_uploaded_while_the_arm_stops_runs_and_has_no_watchdog():
    ctl = _armed_and_speeding()
    tripped = ctl.script
    _feed(ctl, COMMAND_REGISTER, age_s=1.0)
    _cycles(ctl, 1, fed=False)
    with ctl.registers.lock:
        ctl.registers.input_int[0] = 0  # the next client clears the command register, then uploads
    ctl.load_program(ScriptProgram("rtde_control"))
    _cycles(ctl, 100)
    assert ctl.script is not tripped and ctl.script is not None and ctl.script.running
    assert not ctl.arm.busy and ctl.watchdog_stops == 1
    assert not ctl.script.watchdogs, "watchdogs end with their program"
    _feed(ctl, COMMAND_REGISTER, age_s=5.0)
    _cycles(ctl, 5, fed=False)
    assert ctl.script.running and ctl.watchdog_stops == 1


@pytest.mark.parametrize("frequency", [0.0, -5.0, math.nan, math.inf])
def test_set_watchdog_with_an_impossible_frequency_is_a_runtime_error(frequency):
    ctl = _controller()
    _command(ctl, 35, [frequency])
    assert ctl.script is not None and not ctl.script.running and not ctl.script.watchdogs
    assert any("setWatchdog: min_frequency" in m for m in ctl.messages), list(ctl.messages)


def test_the_client_disconnect_stops_the_arm_only_with_the_sim_only_option():
    for option, stops in ((False, 0), (True, 1)):
        ctl = _speeding(_controller(stop_on_client_disconnect=option))
        ctl.registers.released_inputs.add(COMMAND_REGISTER)  # the commanding client went away
        _cycles(ctl, 1, fed=False)
        assert ctl.watchdog_stops == stops, option
        if stops:
            assert "sim-only option" in ctl.messages[-1]


def test_a_watchdog_is_a_period_from_its_arming_or_last_update():
    dog = RtdeWatchdog(COMMAND_REGISTER, 10.0, "stop", armed_at_s=100.0)
    assert dog.period_s == pytest.approx(0.1)
    assert dog.violation(None, 100.09) is None and dog.violation(None, 100.11) is not None
    assert dog.violation(100.05, 100.14) is None and dog.violation(100.05, 100.16) is not None
    assert dog.violation(50.0, 100.05) is None  # an update before the arming: the period counts from the arming
    with pytest.raises(ValueError, match="not modelled"):
        RtdeWatchdog(COMMAND_REGISTER, 10.0, "pause", 0.0)  # type: ignore[arg-type]
