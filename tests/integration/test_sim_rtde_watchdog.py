"""The sim's RTDE watchdog is a UR's: off unless the client's program arms it. Unarmed, a speed command runs through
a client's silence until its speedStop; armed with ur_rtde's setWatchdog and fed by kickWatchdog, an unmodified
client killed (SIGKILL: its socket closes) or stalled (SIGSTOP: connected, silent) while it servos, commands a
speed or waits on an asynchronous move has the arm stopped within the armed period, the sim says why on the bus,
and the next client takes over as usual. The sim-only stop-on-disconnect option (not a UR's) stops at a close."""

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
DISCONNECT_ADDRESS = "127.0.0.64"
WATCHDOG_HZ = 5.0  # the client arms 0.2 s
MARGIN_S = 0.25  # a control period (8 ms), the stop ramp and a loaded machine's jitter: the sim's own reaction
#: the arm at rest as a client sees it adds the stream period, the client's receive thread and this test's poll,
#: each a thread a loaded host wakes late (0.461 s observed for a 0.2 s timeout with two suites side by side)
OBSERVED_MARGIN_S = 0.4

CLIENT = """
import sys, time, rtde_control, rtde_receive
address, mode, watchdog_hz = sys.argv[1], sys.argv[2], float(sys.argv[3])
q0 = rtde_receive.RTDEReceiveInterface(address).getActualQ()
control = rtde_control.RTDEControlInterface(address)
if watchdog_hz > 0:
    assert control.setWatchdog(watchdog_hz)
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
    if watchdog_hz > 0:
        control.kickWatchdog()
    time.sleep(0.008)
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with running_sim(tmp_path_factory.mktemp("watchdog"), ADDRESS, real_time_factor=1.0) as process:
        yield process


@pytest.fixture(scope="module")
def disconnect_sim(tmp_path_factory):
    """A sim with the sim-only option on: the commanding client's disconnect stops the arm."""
    option = "stop_on_client_disconnect = true"
    directory = tmp_path_factory.mktemp("disconnect")
    with running_sim(directory, DISCONNECT_ADDRESS, real_time_factor=1.0, rtde_options=option) as process:
        yield process


def test_unarmed_a_speed_runs_through_the_clients_silence_until_speed_stop(sim):
    """On a UR the RTDE watchdog is opt-in: speedL, half a second with nothing sent, speedStop; the program runs
    on and the next calls succeed (the issue's sequence; the sim used to stop the program here)."""
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    control = rtde_control.RTDEControlInterface(ADDRESS)
    try:
        z0, t0 = receive.getActualTCPPose()[2], receive.getTimestamp()
        assert control.speedL([0, 0, 0.01, 0, 0, 0], 0.25, 0.0)
        # the silence under test (no command, no kick): half a second of the controller's own clock, so a host too
        # slow to keep the sim in real time still gives the watchdog (0.2 s before this issue) its chance to trip
        wait_for(lambda: receive.getTimestamp() - t0 >= 0.5, 10, "half a second of the controller's clock")
        moving = np.max(np.abs(receive.getActualQd())) > 1e-3
        control.speedStop()
        assert moving, "the speed command stopped during the client's silence"
        assert control.isProgramRunning()
        assert receive.getActualTCPPose()[2] - z0 > 0.003, "the TCP rose about 5 mm at 1 cm/s"
        assert len(control.getTCPOffset()) == 6 and len(control.getForwardKinematics()) == 6
    finally:
        control.stopScript()
        control.disconnect()
        receive.disconnect()


@pytest.mark.parametrize(
    ("mode", "fault"),
    [("servo", "kill"), ("speed", "kill"), ("move", "kill"), ("servo", "stall"), ("speed", "stall"), ("move", "stall")],
)
def test_an_armed_watchdog_not_kicked_stops_the_arm_within_its_period(sim, mode, fault):
    _fault_stops_the_arm(sim, mode, fault, WATCHDOG_HZ, 1.0 / WATCHDOG_HZ, "not updated for ")


def test_with_the_sim_only_option_a_closed_connection_stops_the_arm_at_once(disconnect_sim):
    _fault_stops_the_arm(disconnect_sim, "move", "kill", 0.0, 0.0, "disconnected")


def _fault_stops_the_arm(sim, mode: str, fault: str, watchdog_hz: float, period_s: float, expected: str) -> None:
    address = sim.address
    events: list[str] = []
    sub = sim.bus.subscribe(topics.EVENT, lambda e, k: events.append(e.message) if e.event == "rtde_watchdog" else 0)
    receive = rtde_receive.RTDEReceiveInterface(address)
    client = subprocess.Popen(
        [PYTHON, "-c", CLIENT, address, mode, str(watchdog_hz)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert client.stdout is not None and client.stdout.readline().strip() == "moving"
        wait_for(lambda: np.max(np.abs(receive.getActualQd())) > 0.1, 10, "the arm moving")
        time.sleep(0.3)  # well under way, the watchdog fed all along
        assert not events, events
        faulted = time.monotonic()
        client.send_signal(signal.SIGKILL if fault == "kill" else signal.SIGSTOP)
        stopped = _stopped_at(receive, deadline_s=5.0)
        assert stopped is not None, f"the arm kept moving after its client's {fault}"
        limit = period_s + OBSERVED_MARGIN_S
        print(f"{mode} {fault}: the arm at rest {stopped - faulted:.3f} s after (limit {limit:.2f} s)")
        assert stopped - faulted <= limit, f"at rest {stopped - faulted:.3f} s after the {fault} (limit {limit:.2f} s)"
        wait_for(lambda: events, 5, "the sim's rtde_watchdog event")
        assert expected in events[0], events
        if watchdog_hz:  # the sim's own reaction: "input_int_register_0 not updated for 0.207 s (...)"
            silent_s = float(events[0].split(expected)[1].split(" s")[0])
            print(f"  the sim tripped after {silent_s:.3f} s without an update (period {period_s:g} s)")
            assert silent_s <= period_s + MARGIN_S, events[0]
        client.kill()
        client.wait(10)
        time.sleep(0.3)  # the joint servos settle on the stopped target
        q = receive.getActualQ()
        time.sleep(0.5)
        # settling of the joint servos only (< 2 mrad); a stale command would move it 0.2 rad in this time
        assert np.max(np.abs(np.array(receive.getActualQ()) - q)) < 2e-3, "stale registers moved the arm again"
        # the next client uploads the program again and drives the arm as usual
        control = rtde_control.RTDEControlInterface(address)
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


def test_another_client_that_claims_a_spare_register_and_leaves_does_not_stop_the_arm(disconnect_sim):
    """Only the client holding the program's command register is the commanding one (found by the fuzz bench:
    its mutated packets claim spare registers and close; that must not stop a push in progress)."""
    import socket

    from protocols import rtde_wire as wire

    sim, address = disconnect_sim, DISCONNECT_ADDRESS
    events: list[str] = []
    sub = sim.bus.subscribe(topics.EVENT, lambda e, k: events.append(e.message) if e.event == "rtde_watchdog" else 0)
    receive = rtde_receive.RTDEReceiveInterface(address)
    control = rtde_control.RTDEControlInterface(address)
    try:
        q0 = receive.getActualQ()
        target = list(q0)
        target[0] -= 0.6
        assert control.moveJ(target, 0.3, 1.0, True)  # asynchronous: about 2 s on its way
        wait_for(lambda: np.max(np.abs(receive.getActualQd())) > 0.1, 10, "the arm moving")
        with socket.create_connection((address, 30004), timeout=2.0) as stray:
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
