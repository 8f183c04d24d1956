"""The register protocol of the control script, driven the way the ur_rtde client drives it."""

import numpy as np

from services.sim import ur_kinematics as kin
from services.sim.control_script import ControlScript
from services.sim.motion import ArmController
from services.sim.registers import RegisterStore
from services.sim.script_upload import ScriptProgram

HOME = np.array([1.57, -1.9, 1.9, -1.57, -1.57, 0.0])


class Cell:
    def __init__(self, offset=0):
        self.regs = RegisterStore()
        self.arm = ArmController(kin.UR5, HOME.copy())
        self.stopped = False
        self.off = offset
        self.script = ControlScript(
            ScriptProgram("rtde_control", offset, offset),
            self.regs,
            self.arm,
            lambda: self.arm.q,
            lambda: self.stopped,
        )

    def send(self, cmd, doubles=(), ints=()):
        self.regs.input_int[self.off] = cmd
        for i, v in enumerate(ints, start=1):
            self.regs.input_int[self.off + i] = v
        for i, v in enumerate(doubles):
            self.regs.input_double[self.off + i] = v

    def cycles(self, n=1):
        for _ in range(n):
            self.script.cycle()
            self.arm.step(0.008)

    @property
    def state(self):
        return self.regs.output_int[self.off]


def test_ready_then_done_then_ready_after_clear_with_upper_range_registers():
    cell = Cell(offset=24)
    assert cell.state == 1
    cell.send(47)  # isSteady
    cell.cycles()
    assert cell.state == 2 and cell.regs.output_int[25] == 1
    cell.cycles(3)
    assert cell.state == 2, "holds done until the client clears"
    cell.send(0)
    cell.cycles()
    assert cell.state == 1


def test_blocking_movej_signals_done_only_at_the_end():
    cell = Cell()
    target = HOME + np.array([0.2, 0, 0, 0, 0, 0])
    cell.send(1, [*target, 1.0, 1.4], ints=[0])
    cell.cycles()
    assert cell.state == 1 and cell.arm.busy
    for _ in range(500):
        cell.cycles()
        if cell.state == 2:
            break
    assert cell.state == 2
    assert np.allclose(cell.arm.q, target)


def test_async_progress_word_runs_then_finishes():
    cell = Cell()
    pose = kin.matrix_to_pose(kin.forward(kin.UR5, HOME))
    pose[0] += 0.05
    word0 = cell.regs.output_int[2]
    assert word0 & 0x8000 == 0  # written -1 at start-up: not running
    cell.send(3, [*pose, 0.25, 1.2], ints=[1])
    cell.cycles()
    assert cell.state == 2
    running = cell.regs.output_int[2]
    assert running & 0x8000 and (running >> 24) == 1  # op id 1, running, progress 0
    for _ in range(500):
        cell.cycles()
    assert cell.regs.output_int[2] & 0x8000 == 0


def test_ik_failure_stops_the_program_like_a_runtime_error():
    cell = Cell()
    cell.send(46, [2.0, 0.0, 0.3, 0.0, 3.14, 0.0])
    cell.cycles()
    assert not cell.script.running


def test_stop_script_ends_without_a_done_signal():
    cell = Cell()
    cell.send(255)
    cell.cycles()
    assert not cell.script.running and cell.state == 1


def test_motion_is_refused_during_a_protective_stop():
    cell = Cell()
    cell.stopped = True
    cell.send(1, [*(HOME + 0.1), 1.0, 1.4], ints=[0])
    cell.cycles()
    assert cell.state == 2 and not cell.arm.busy
