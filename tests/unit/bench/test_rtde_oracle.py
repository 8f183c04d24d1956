"""The fuzz bench's judge of RTDE packets: what a UR controller does with each framed packet, written from the
protocol (replies by type, silence, or the close of the connection)."""

from __future__ import annotations

import struct

from protocols import rtde_wire as wire
from services.tools.bench.rtde_oracle import RtdeOracle, dashboard_reply


def test_requests_get_their_reply_type_and_framing_errors_close() -> None:
    oracle = RtdeOracle()
    (version,) = oracle.feed(wire.packet(wire.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)))
    assert version.reply == wire.REQUEST_PROTOCOL_VERSION and version.accepted is True
    (bad_version,) = oracle.feed(wire.packet(wire.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 9)))
    assert bad_version.accepted is False
    (outputs,) = oracle.feed(wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"timestamp,"))
    assert outputs.reply == wire.CONTROL_PACKAGE_SETUP_OUTPUTS and outputs.accepted is True
    (unknown,) = oracle.feed(wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"nothing,"))
    assert unknown.accepted is False
    (closed,) = oracle.feed(b"\x00\x01Z")  # size smaller than the header
    assert closed.close.startswith("framing") and oracle.closed
    assert oracle.feed(wire.packet(wire.GET_URCONTROL_VERSION)) == []  # nothing after a close


def test_a_truncated_packet_waits_for_the_rest_and_data_needs_a_recipe_learnt_from_the_reply() -> None:
    oracle = RtdeOracle()
    whole = wire.packet(wire.GET_URCONTROL_VERSION)
    assert oracle.feed(whole[:2]) == []
    (late,) = oracle.feed(whole[2:])
    assert late.reply == wire.GET_URCONTROL_VERSION
    (setup,) = oracle.feed(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_41,"))
    assert setup.accepted is None  # may be IN_USE: learnt from the controller's answer
    oracle.learn(setup, bytes([1]) + b"INT32")
    (data,) = oracle.feed(wire.packet(wire.DATA_PACKAGE, b"\x01" + struct.pack(">i", 3)))
    assert data.silent
    (short,) = oracle.feed(wire.packet(wire.DATA_PACKAGE, b"\x01\x00"))
    assert "too short" in short.close
    stranger = RtdeOracle()
    (unknown,) = stranger.feed(wire.packet(wire.DATA_PACKAGE, b"\x07" + bytes(8)))
    assert "never set up" in unknown.close


def test_setup_names_that_are_not_ascii_close_and_the_dashboard_echoes_what_it_cannot_understand() -> None:
    (bad,) = RtdeOracle().feed(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"\xff\xfe,"))
    assert "ASCII" in bad.close
    assert dashboard_reply(b"  hello \x00 ") == "could not understand: 'hello \x00'"
