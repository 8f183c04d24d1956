"""The controller's IO as RTDE input packages set it and the receive stream reports it (RTDE guide fields):
masks change only their bits, analog outputs read back in amperes or volts, the speed slider, input bits;
a NaN or out-of-range value changes nothing and is named."""

from __future__ import annotations

import math

import pytest

from services.sim.controller_io import ControllerIo


def test_digital_outputs_change_only_the_masked_bits_of_their_group():
    io = ControllerIo()
    io.apply({"standard_digital_output_mask": 1 << 3, "standard_digital_output": 0xFF})
    assert io.snapshot().digital_output_bits == 1 << 3
    io.apply({"configurable_digital_output_mask": 1 << 0, "configurable_digital_output": 1})
    io.apply({"tool_digital_output_mask": 0b10, "tool_digital_output": 0b10})
    assert io.snapshot().digital_output_bits == (1 << 3) | (1 << 8) | (1 << 17)
    io.apply({"standard_digital_output_mask": 1 << 3, "standard_digital_output": 0})
    assert io.snapshot().digital_output_bits == (1 << 8) | (1 << 17)
    io.apply({"tool_digital_output_mask": 0xFF, "tool_digital_output": 0xFF})  # a tool has 2 outputs only
    assert io.snapshot().digital_output_bits >> 16 == 0b11


def test_analog_outputs_read_back_in_amperes_or_volts_with_their_types():
    io = ControllerIo()
    io.apply({"standard_analog_output_mask": 1, "standard_analog_output_type": 1, "standard_analog_output_0": 0.25})
    io.apply({"standard_analog_output_mask": 2, "standard_analog_output_type": 0, "standard_analog_output_1": 0.5})
    snap = io.snapshot()
    assert snap.standard_analog_output == pytest.approx((2.5, 0.012))  # 0-10 V, 4-20 mA
    assert snap.analog_io_types == 1 << 2  # output 0 voltage, output 1 current


def test_the_speed_slider_and_input_bits():
    io = ControllerIo()
    assert io.snapshot().speed_fraction == 1.0
    io.apply({"speed_slider_mask": 0, "speed_slider_fraction": 0.1})  # mask off: no change
    assert io.snapshot().speed_fraction == 1.0
    io.apply({"speed_slider_mask": 1, "speed_slider_fraction": 0.3})
    io.apply({"input_bit_registers0_to_31": 5, "input_bit_registers32_to_63": 1})
    snap = io.snapshot()
    assert snap.speed_fraction == 0.3 and snap.input_bits == 5 | (1 << 32)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -0.1, 1.5])
def test_impossible_numbers_change_nothing_and_are_named(bad):
    io = ControllerIo()
    io.apply({"speed_slider_mask": 1, "speed_slider_fraction": 0.4})
    refused = io.apply({"speed_slider_mask": 1, "speed_slider_fraction": bad})
    refused += io.apply({"standard_analog_output_mask": 1, "standard_analog_output_type": 1,
                         "standard_analog_output_0": bad})  # fmt: skip
    assert io.snapshot().speed_fraction == 0.4 and io.snapshot().standard_analog_output[0] == pytest.approx(0.004)
    assert len(refused) == 2 and "speed_slider_fraction" in refused[0] and "standard_analog_output_0" in refused[1]
