"""The controller's IO that RTDE clients set (ur_rtde's RTDEIOInterface) and the receive stream reports back, as
Universal Robots' RTDE guide defines the fields. Pure logic: one IO state, the data package's IO fields applied to
it, the stream's output fields read from a snapshot of it.

- Digital outputs: `<group>_digital_output_mask` names the bits a package changes, `<group>_digital_output`
  their values; `actual_digital_output_bits` reports them: bits 0-7 standard, 8-15 configurable, 16-17 tool.
- Analog outputs: `standard_analog_output_mask` (bit 0: output 0, bit 1: output 1), `standard_analog_output_type`
  (per output: 0 current, 1 voltage) and `standard_analog_output_0/1` (the fraction 0-1 of the range). The stream
  reports `standard_analog_output0/1` in amperes (4-20 mA) or volts (0-10 V) and the types in `analog_io_types`
  (bit 2: output 0, bit 3: output 1; 1 = voltage).
- Speed slider: `speed_slider_mask` bit 0 set: `speed_slider_fraction` (0-1) is the new slider position; the
  stream reports it as `target_speed_fraction`, and `speed_scaling` (no safety scaling in the sim) is the same.
- Input bit registers 0-63: `input_bit_registers0_to_31` / `32_to_63`, readable in the stream too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: (mask field, value field, first bit in actual_digital_output_bits, number of outputs)
DIGITAL_GROUPS = (
    ("standard_digital_output_mask", "standard_digital_output", 0, 8),
    ("configurable_digital_output_mask", "configurable_digital_output", 8, 8),
    ("tool_digital_output_mask", "tool_digital_output", 16, 2),
)
#: UR controller analog outputs: 4-20 mA in current mode, 0-10 V in voltage mode (CB3 / e-Series user manuals)
CURRENT_RANGE_A = (0.004, 0.020)
VOLTAGE_RANGE_V = (0.0, 10.0)
ANALOG_OUTPUT_TYPE_BIT0 = 2  # analog_io_types: bits 0-1 the inputs, 2-3 the outputs


@dataclass(frozen=True)
class IoSnapshot:
    digital_output_bits: int = 0
    analog_io_types: int = 0
    standard_analog_output: tuple[float, float] = (CURRENT_RANGE_A[0], CURRENT_RANGE_A[0])
    speed_fraction: float = 1.0
    input_bits: int = 0  # input bit registers 0-63, bit n = register n


@dataclass
class ControllerIo:
    digital_output_bits: int = 0
    analog_voltage: list[bool] = field(default_factory=lambda: [False, False])
    analog_fraction: list[float] = field(default_factory=lambda: [0.0, 0.0])
    speed_fraction: float = 1.0
    input_bits: int = 0

    def apply(self, values: dict[str, object]) -> list[str]:
        """Apply one data package's IO fields (others are ignored); what it refused, one line per field (an
        out-of-range or non-finite number changes nothing: the rest of the package still applies)."""
        refused: list[str] = []
        for mask_name, value_name, first_bit, count in DIGITAL_GROUPS:
            if mask_name in values and value_name in values:
                mask = _int(values, mask_name) & ((1 << count) - 1)
                value = _int(values, value_name)
                self.digital_output_bits &= ~(mask << first_bit)
                self.digital_output_bits |= (value & mask) << first_bit
        if "standard_analog_output_mask" in values:
            refused += self._apply_analog(values)
        if _int(values, "speed_slider_mask") & 1:
            fraction = _float(values, "speed_slider_fraction")
            if math.isfinite(fraction) and 0.0 <= fraction <= 1.0:
                self.speed_fraction = fraction
            else:
                refused.append(f"speed_slider_fraction {fraction} ignored: must be within [0, 1]")
        for name, shift in (("input_bit_registers0_to_31", 0), ("input_bit_registers32_to_63", 32)):
            if name in values:
                self.input_bits = (self.input_bits & ~(0xFFFFFFFF << shift)) | (_int(values, name) << shift)
        return refused

    def _apply_analog(self, values: dict[str, object]) -> list[str]:
        refused = []
        mask = _int(values, "standard_analog_output_mask")
        types = _int(values, "standard_analog_output_type")
        for n in (0, 1):
            if not mask & (1 << n):
                continue
            fraction = _float(values, f"standard_analog_output_{n}")
            if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
                refused.append(f"standard_analog_output_{n} {fraction} ignored: a fraction of the range, [0, 1]")
                continue
            self.analog_voltage[n] = bool(types & (1 << n))
            self.analog_fraction[n] = fraction
        return refused

    def snapshot(self) -> IoSnapshot:
        outputs = []
        for n in (0, 1):
            low, high = VOLTAGE_RANGE_V if self.analog_voltage[n] else CURRENT_RANGE_A
            outputs.append(low + (high - low) * self.analog_fraction[n])
        types = sum(1 << (ANALOG_OUTPUT_TYPE_BIT0 + n) for n in (0, 1) if self.analog_voltage[n])
        return IoSnapshot(
            digital_output_bits=self.digital_output_bits,
            analog_io_types=types,
            standard_analog_output=(outputs[0], outputs[1]),
            speed_fraction=self.speed_fraction,
            input_bits=self.input_bits,
        )


def _int(values: dict[str, object], name: str) -> int:
    """An integer field of the package (0 when the package does not carry it)."""
    value = values.get(name, 0)
    return int(value) if isinstance(value, int | float) else 0


def _float(values: dict[str, object], name: str) -> float:
    """A double field of the package (NaN when the package does not carry it: refused as not a number)."""
    value = values.get(name, math.nan)
    return float(value) if isinstance(value, int | float) else math.nan
