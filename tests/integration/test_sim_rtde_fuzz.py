"""The simulated controller survives malformed, truncated and random RTDE traffic and abrupt disconnects,
and keeps serving the well-behaved clients connected beside it."""

from __future__ import annotations

import contextlib
import socket
import struct
import time

import numpy as np
import pytest
import rtde_control
import rtde_receive

from protocols import rtde_wire as wire
from tests.helpers import wait_for
from tests.sim_process import running_sim

ADDRESS = "127.0.0.22"
FUZZ_CASES = 400
FUZZ_BUDGET_S = 40.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with running_sim(tmp_path_factory.mktemp("fuzz"), ADDRESS) as process:
        yield process


def _connect(port=30004):
    sock = socket.create_connection((ADDRESS, port), timeout=2.0)
    sock.settimeout(0.3)
    return sock


def _exchange(sock, data):
    sock.sendall(data)
    try:
        return sock.recv(65536)
    except (TimeoutError, ConnectionError):
        return b""


def test_unknown_names_get_not_found(sim):
    with _connect() as sock:
        reply = _exchange(
            sock,
            wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"timestamp,no_such_field,"),
        )
        size, kind = wire.HEADER.unpack_from(reply)
        assert kind == wire.CONTROL_PACKAGE_SETUP_OUTPUTS
        assert reply[3] == 0  # no recipe
        assert reply[4:size].decode() == "DOUBLE,NOT_FOUND"
        reply = _exchange(sock, wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_3,bogus,"))
        assert reply[3] == 0 and reply[4:].decode() == "INT32,NOT_FOUND"
    with pytest.raises(RuntimeError):
        rtde_receive.RTDEReceiveInterface(ADDRESS, -1.0, ["timestamp", "no_such_field"])


def _random_case(rng: np.random.Generator) -> bytes:
    kind = int(rng.integers(0, 7))
    if kind == 0:  # random bytes
        return rng.bytes(int(rng.integers(1, 300)))
    if kind == 1:  # valid header, known type, random payload
        t = int(rng.choice(sorted(wire.KNOWN_TYPES)))
        return wire.packet(t, rng.bytes(int(rng.integers(0, 120))))
    if kind == 2:  # a header promising more than is sent
        return struct.pack(">HB", int(rng.integers(50, 65535)), wire.DATA_PACKAGE) + rng.bytes(10)
    if kind == 3:  # size smaller than the header
        return struct.pack(">HB", int(rng.integers(0, 3)), wire.DATA_PACKAGE)
    if kind == 4:  # a data package for a recipe never set up
        return wire.packet(wire.DATA_PACKAGE, bytes([int(rng.integers(0, 255))]) + rng.bytes(20))
    if kind == 5:  # a truncated data package after a real input setup
        setup = wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_double_register_30,")
        return setup + wire.packet(wire.DATA_PACKAGE, b"\x01\x00\x01")
    # setup requests with garbage names, not ASCII
    return wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 500.0) + rng.bytes(40))


def test_random_traffic_and_abrupt_disconnects_leave_other_clients_served(sim):
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    try:
        rng = np.random.default_rng(11)
        started = time.monotonic()
        for case in range(FUZZ_CASES):
            if time.monotonic() - started > FUZZ_BUDGET_S:
                break
            port = (30004, 30004, 30004, 29999, 30003)[case % 5]
            try:
                with _connect(port) as sock:
                    data = _random_case(rng) if port == 30004 else rng.bytes(int(rng.integers(1, 200))) + b"\n"
                    sock.sendall(data)
                    if case % 3 == 0:  # sometimes wait for an answer, sometimes slam the door
                        with contextlib.suppress(TimeoutError, ConnectionError):
                            sock.recv(4096)
                    else:
                        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            except ConnectionError:
                pass
            assert sim.proc.poll() is None, "the sim died during fuzzing"
        t0 = receive.getTimestamp()
        wait_for(lambda: receive.getTimestamp() > t0 + 0.1, 10, "the bystander's stream to keep flowing")
        assert receive.isConnected()
        control = rtde_control.RTDEControlInterface(ADDRESS)
        q = receive.getActualQ()
        target = list(q)
        target[0] += 0.05
        assert control.moveJ(target, 1.0, 1.4)
        control.stopScript()
        control.disconnect()
    finally:
        receive.disconnect()
    log = sim.log_path.read_text()
    assert "Traceback" not in log, log[-3000:]
