"""The robot service arms UR's RTDE watchdog itself (ur_rtde setWatchdog at `arm_watchdog_min_frequency_hz`) and
feeds it only while it is alive: the robot service SIGSTOPped mid-push, and separately its ur_rtde worker, has the
controller stop the arm within the watchdog's period (+ 0.25 s for the sim's control cycle and the stop ramp), and
the robot pushes again once it runs again (a hung worker costs one call deadline and is replaced)."""

from __future__ import annotations

import signal
import threading
import time

import numpy as np
import psutil
import pytest
import rtde_receive

from lab_config.cell import CellConfig
from protocols import topics
from protocols.bus import BusError
from protocols.messages import PushRequest
from protocols.push_geometry import sample_push
from services.robot.config import RobotConfig
from services.runtime.bounded_wait import wait_until
from tests.helpers import wait_for
from tests.lab_processes import lab_service
from tests.sim_process import running_sim

ADDRESS = "127.0.0.66"
FOOTPRINT = CellConfig().box.footprint
PERIOD_S = 1.0 / RobotConfig().arm_watchdog_min_frequency_hz
MARGIN_S = 0.25  # the sim's control period (8 ms), the stop ramp at push or transit speed, a loaded host's jitter
#: the arm at rest as this test sees it adds the stream, ur_rtde's receive thread and the poll (see the sim's
#: watchdog test: 0.46 s seen for 0.2 s with two suites side by side)
OBSERVED_MARGIN_S = 0.4
AT_REST_M_S = 0.001  # TCP speed below 1 mm/s (pushes go at 20 mm/s, transits at 500)


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    with running_sim(tmp_path_factory.mktemp("robot_watchdog"), ADDRESS, real_time_factor=1.0) as sim:
        truths: list = []
        sim.bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
        with lab_service(sim, "robot", f'arm_host = "{ADDRESS}"') as robot:
            yield sim, robot, truths


@pytest.mark.parametrize("hung", ["robot service", "ur_rtde worker"])
def test_a_hung_robot_has_the_controller_stop_the_arm_mid_push_within_the_watchdog_period(cell, hung):
    sim, robot, truths = cell
    events: list = []
    sub = sim.bus.subscribe(topics.EVENT, lambda e, k: events.append(e))
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    rng = np.random.default_rng(7)
    answers: list = []
    wait_for(lambda: truths, 20, "the box's ground truth")

    def push(request_id: str) -> None:
        spec = sample_push(rng, FOOTPRINT, 0.05)
        request = PushRequest(request_id=request_id, object_pose=truths[-1].pose, push=spec)
        try:
            answers.append(sim.bus.query(topics.EXECUTE_PUSH, request, timeout_s=30))
        except BusError as exc:
            answers.append(exc)

    target = psutil.Process(robot.pid) if hung == "robot service" else _worker(robot.pid)
    thread = threading.Thread(target=push, args=(f"hung-{hung}",))
    try:
        thread.start()
        wait_for(lambda: any(e.event == "push_contact" for e in events), 30, "the pusher at the box")
        wait_for(lambda: _tcp_speed(receive) > 0.01, 20, "the arm pushing (20 mm/s)")
        assert not [e for e in events if e.event == "rtde_watchdog"], "the watchdog tripped while the robot was alive"
        hung_at = time.monotonic()
        target.send_signal(signal.SIGSTOP)
        at_rest = wait_until(lambda: _tcp_speed(receive) < AT_REST_M_S and time.monotonic(), 5.0, "the arm at rest",
                             period_s=0.002)  # fmt: skip
        tripped = wait_for(lambda: [e for e in events if e.event == "rtde_watchdog"], 5, "the sim's watchdog event")
        silent_s = float(tripped[0].message.split("not updated for ")[1].split(" s")[0])
        print(f"{hung} stopped: the arm at rest {at_rest - hung_at:.3f} s after, the sim tripped {silent_s:.3f} s "
              f"after the last kick (period {PERIOD_S:g} s)")  # fmt: skip
        assert silent_s <= PERIOD_S + MARGIN_S, tripped[0].message
        assert at_rest - hung_at <= PERIOD_S + OBSERVED_MARGIN_S, f"at rest {at_rest - hung_at:.3f} s after"
    finally:
        target.send_signal(signal.SIGCONT)
        thread.join(60)
        sub.close()
        receive.disconnect()
    assert answers and not getattr(answers[0], "ok", False), f"the stopped push reported a success: {answers}"
    push(f"after-{hung}")  # the robot re-uploads the control script (and re-arms the watchdog), then pushes
    assert getattr(answers[-1], "ok", False), answers[-1]


def _worker(robot_pid: int) -> psutil.Process:
    children = [p for p in psutil.Process(robot_pid).children() if "ur_rtde_worker" in " ".join(p.cmdline())]
    assert len(children) == 1, children
    return children[0]


def _tcp_speed(receive: rtde_receive.RTDEReceiveInterface) -> float:
    return float(np.linalg.norm(receive.getActualTCPSpeed()[:3]))
