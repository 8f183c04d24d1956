"""RTDE packets a broken or hostile client sends (port 30004): the packets a real ur_rtde session sends, mutated
(bit flips, bytes overwritten, cut short, grown, a wrong size or type byte, NaN and absurd frequencies, names
that are not names, data for recipes never set up) and mixed with plain garbage. `pushlab bench fuzz` sends
them to the sim; the sim must answer or close that one connection, never stall the others."""

from __future__ import annotations

import random
import struct
from collections.abc import Iterator

from protocols import rtde_wire as wire

#: what a receive session sends, in order (names from the ur_rtde receive interface), as packets to mutate
_SESSION = (
    wire.packet(wire.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)),
    wire.packet(wire.GET_URCONTROL_VERSION),
    wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"timestamp,actual_q,robot_mode,"),
    wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_double_register_40,input_int_register_41,"),
    wire.packet(wire.CONTROL_PACKAGE_START),
    wire.packet(wire.DATA_PACKAGE, b"\x01" + struct.pack(">di", 0.5, 3)),
    wire.packet(wire.CONTROL_PACKAGE_PAUSE),
)

KINDS = (
    "intact",
    "bit_flip",
    "overwrite",
    "truncate",
    "grow",
    "size_byte",
    "type_byte",
    "bad_frequency",
    "bad_names",
    "unknown_recipe",
    "garbage",
)


def rtde_mutations(seed: int = 0) -> Iterator[tuple[str, bytes]]:
    """An endless stream of (kind, bytes); `intact` ones are the session's own packets (a fuzz stream stays close
    enough to a real one to reach deep into the server)."""
    rng = random.Random(seed)
    while True:
        for kind in KINDS:
            yield kind, _one(kind, rng)


def _one(kind: str, rng: random.Random) -> bytes:
    base = rng.choice(_SESSION)
    if kind == "intact":
        return base
    if kind == "bit_flip":
        out = bytearray(base)
        for _ in range(rng.randrange(1, 4)):
            out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
        return bytes(out)
    if kind == "overwrite":
        out = bytearray(base)
        at = rng.randrange(len(out))
        out[at : at + 4] = rng.randbytes(4)
        return bytes(out)
    if kind == "truncate":
        return base[: rng.randrange(1, len(base))]
    if kind == "grow":
        return base + rng.randbytes(rng.randrange(1, 64))
    if kind == "size_byte":
        return struct.pack(">H", rng.choice([0, 1, 2, 3, len(base) - 1, len(base) + 7, 65535])) + base[2:]
    if kind == "type_byte":
        return base[:2] + bytes([rng.randrange(256)]) + base[3:]
    if kind == "bad_frequency":
        hz = rng.choice([float("nan"), float("inf"), -125.0, 0.0, 1e12, 5e-324])
        return wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", hz) + b"timestamp,")
    if kind == "bad_names":
        names = rng.choice(
            [b"\xff\xfe,", b"," * 500, b"output_int_register_" + b"9" * 5000 + b",", b"x" * 60000, b"timestamp"]
        )
        kind_byte = rng.choice([wire.CONTROL_PACKAGE_SETUP_OUTPUTS, wire.CONTROL_PACKAGE_SETUP_INPUTS])
        prefix = struct.pack(">d", 500.0) if kind_byte == wire.CONTROL_PACKAGE_SETUP_OUTPUTS else b""
        return wire.packet(kind_byte, (prefix + names)[: wire.MAX_PACKET_BYTES - wire.HEADER.size])
    if kind == "unknown_recipe":
        return wire.packet(wire.DATA_PACKAGE, bytes([rng.randrange(2, 256)]) + rng.randbytes(rng.randrange(0, 40)))
    if kind == "garbage":
        return rng.randbytes(rng.randrange(1, 300))
    raise ValueError(f"unknown RTDE mutation kind {kind!r}")
