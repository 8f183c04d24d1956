"""The sim's RTDE watchdog, like a real program's rtde_set_watchdog(..., "stop"): an unmodified ur_rtde client
killed (SIGKILL: its socket closes) while it servos, while it commands a speed, or in the middle of an asynchronous
move, or stalled (SIGSTOP: connected but silent) while it servos or commands a speed: the arm stops within the
configured time, the sim says why on the bus, and the next client takes over as usual."""

from __future__ import annotations

import signal
import subprocess
import time

import numpy as np
import pytest
import rtde_control
import rtde_receive

from protocols import topics
from services.runtime.bounded_wait import wait_until
from tests.helpers import PYTHON, REPO, wait_for
from tests.sim_process import running_sim

ADDRESS = "127.0.0.63"
MARGIN_S = 0.25  # a control period (8 ms), the stop ramp and a loaded machine's jitter: the sim's own reaction
#: the arm at rest as a client sees it adds the stream period, the client's receive thread and this test's poll,
#: each a thread a loaded host wakes late (0.461 s observed for a 0.2 s timeout with two suites side by side)
OBSERVED_MARGIN_S = 0.4

CLIENT = """
import sys, time, rtde_control, rtde_receive
address, mode = sys.argv[1], sys.argv[2]
q0 = rtde_receive.RTDEReceiveInterface(address).getActualQ()
control = rtde_control.RTDEControlInterface(address)
if mode == "move":
    q = list(q0); q[0] -= 1.2
    control.moveJ(q, 0.3, 1.0, True)  # asynchronous: returns at once, the arm moves for seconds
print("moving", flush=True)
t0 = time.monotonic()
while True:
    t = time.monotonic() - t0
    if mode == "servo":
        q = list(q0); q[5] = q0[5] + 0.4 * t  # a target running away at 0.4 rad/s: it never settles
        control.servoJ(q, 0.0, 0.0, 0.008, 0.1, 300)
    elif mode == "speed":
        control.speedJ([0, 0, 0, 0, 0, 0.4], 2.0, 0.008)
    time.sleep(0.008)
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with running_sim(tmp_path_factory.mktemp("watchdog"), ADDRESS, real_time_factor=1.0) as process:
        yield process


@pytest.mark.parametrize(
    ("mode", "fault"),
    [("servo", "kill"), ("speed", "kill"), ("move", "kill"), ("servo", "stall"), ("speed", "stall")],
)
def test_a_killed_or_stalled_client_has_the_arm_stopped_within_the_watchdog_time(sim, mode, fault):
    rtde = sim.lab.services["sim"].rtde
    events: list[str] = []
    sub = sim.bus.subscribe(topics.EVENT, lambda e, k: events.append(e.message) if e.event == "rtde_watchdog" else 0)
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    client = subprocess.Popen(
        [PYTHON, "-c", CLIENT, ADDRESS, mode], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        assert client.stdout is not None and client.stdout.readline().strip() == "moving"
        wait_for(lambda: np.max(np.abs(receive.getActualQd())) > 0.1, 10, "the arm moving")
        time.sleep(0.3)  # well under way
        killed = time.monotonic()
        client.send_signal(signal.SIGKILL if fault == "kill" else signal.SIGSTOP)
        stopped = _stopped_at(receive, deadline_s=5.0)
        assert stopped is not None, f"the arm kept moving after its client's {fault}"
        timeout_s = rtde.watchdog_timeout_s if fault == "stall" else 0.0
        limit = timeout_s + OBSERVED_MARGIN_S
        print(f"{mode} {fault}: the arm stopped {stopped - killed:.3f} s after (limit {limit:.2f} s)")
        assert stopped - killed <= limit, f"stopped {stopped - killed:.3f} s after the {fault} (limit {limit:.2f} s)"
        wait_for(lambda: events, 5, "the sim's rtde_watchdog event")
        expected = "no RTDE input" if fault == "stall" else "disconnected"
        assert expected in events[0], events
        if fault == "stall":  # the sim's own reaction: "no RTDE input for 0.21 s during SpeedMove (timeout 0.2 s)"
            silent_s = float(events[0].split("no RTDE input for ")[1].split(" s")[0])
            assert silent_s <= timeout_s + MARGIN_S, events[0]
        client.kill()
        client.wait(10)
        time.sleep(0.3)  # the joint servos settle on the stopped target
        q = receive.getActualQ()
        time.sleep(0.5)
        # settling of the joint servos only (< 2 mrad); a stale command would move it 0.2 rad in this time
        assert np.max(np.abs(np.array(receive.getActualQ()) - q)) < 2e-3, "stale registers moved the arm again"
        # the next client uploads the program again and drives the arm as usual
        control = rtde_control.RTDEControlInterface(ADDRESS)
        try:
            target = list(q)
            target[5] -= 0.05
            assert control.moveJ(target, 1.0, 1.4)
        finally:
            control.stopScript()
            control.disconnect()
    finally:
        if client.poll() is None:
            client.kill()
        sub.close()
        receive.disconnect()


def _stopped_at(receive, deadline_s: float) -> float | None:
    """When every joint speed first fell below 0.01 rad/s (polled at 2 ms), or None by the deadline."""
    try:
        return wait_until(lambda: np.max(np.abs(receive.getActualQd())) < 0.01 and time.monotonic(), deadline_s,
                          "the arm at rest", period_s=0.002)  # fmt: skip
    except TimeoutError:
        return None


def test_another_client_that_claims_a_spare_register_and_leaves_does_not_stop_the_arm(sim):
    """Only the client holding the program's command register is the commanding one (found by the fuzz bench:
    its mutated packets claim spare registers and close; that must not stop a push in progress)."""
    import socket

    from protocols import rtde_wire as wire

    events: list[str] = []
    sub = sim.bus.subscribe(topics.EVENT, lambda e, k: events.append(e.message) if e.event == "rtde_watchdog" else 0)
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    control = rtde_control.RTDEControlInterface(ADDRESS)
    try:
        q0 = receive.getActualQ()
        target = list(q0)
        target[0] -= 0.6
        assert control.moveJ(target, 0.3, 1.0, True)  # asynchronous: about 2 s on its way
        wait_for(lambda: np.max(np.abs(receive.getActualQd())) > 0.1, 10, "the arm moving")
        with socket.create_connection((ADDRESS, 30004), timeout=2.0) as stray:
            stray.sendall(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_40,"))
            assert stray.recv(65536)  # the recipe was granted: the spare register is this client's
        time.sleep(0.3)
        assert np.max(np.abs(receive.getActualQd())) > 0.1, "the arm stopped when a stray client left"
        wait_for(lambda: np.max(np.abs(np.array(receive.getActualQ()) - np.array(target))) < 1e-3, 10, "the target")
        assert not events, events
        assert control.moveJ(q0, 1.0, 1.4)
    finally:
        control.stopScript()
        control.disconnect()
        sub.close()
        receive.disconnect()
