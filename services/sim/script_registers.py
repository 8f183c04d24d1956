"""The ur_rtde control script's view of the RTDE registers: the int and double inputs and outputs at the
offsets its program was uploaded with, and whether a pass of the script changed an output (then the streams send
at once). Pure: a RegisterStore in memory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.sim.motion import MotionFault
from services.sim.registers import RegisterStore
from services.sim.script_upload import ScriptProgram


class CommandRefused(MotionFault):
    """A command's arguments are out of range: a real controller stops the program with a runtime error."""


@dataclass
class ScriptRegisters:
    program: ScriptProgram
    regs: RegisterStore
    changed: bool = False

    def in_int(self, i: int) -> int:
        return int(self.regs.input_int[i + self.program.int_offset])

    def in_doubles(self, start: int, n: int) -> np.ndarray:
        o = start + self.program.float_offset
        return np.array(self.regs.input_double[o : o + n], dtype=float)

    def in_double(self, i: int) -> float:
        return float(self.regs.input_double[i + self.program.float_offset])

    def out_int(self, i: int, value: int) -> None:
        j = i + self.program.int_offset
        if self.regs.output_int[j] != int(value):
            self.regs.output_int[j] = int(value)
            self.changed = True

    def out_doubles(self, values: np.ndarray) -> None:
        o = self.program.float_offset
        new = [float(v) for v in values]
        if self.regs.output_double[o : o + 6] != new:
            self.regs.output_double[o : o + 6] = new
            self.changed = True

    def sent_with_command(self, first: int, count: int) -> bool:
        """Whether the data package that carried this command also wrote these input double registers."""
        written = self.regs.command_doubles.get(self.program.int_offset)
        if written is None:  # registers written directly (no RTDE package): take them as sent
            return True
        o = self.program.float_offset
        return all(first + o + i in written for i in range(count))
