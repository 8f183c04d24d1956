"""The robot service under trouble: a push it cannot do is refused without moving; killed mid-push (SIGKILL) and
started again, it takes over the arm and pushes again; the arm (the sim) killed mid-push: that push is answered
as failed in time, and the robot reconnects when the arm is back."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np

from lab_config.cell import CellConfig
from protocols import topics
from protocols.bus import BusError
from protocols.messages import PushRequest, PushResult, SE2Pose
from protocols.push_geometry import sample_push
from services.runtime.service_processes import service_process
from tests.helpers import wait_for
from tests.lab_processes import lab_service
from tests.sim_process import running_sim

ADDRESS = "127.0.0.27"
FOOTPRINT = CellConfig().box.footprint


def test_refusal_then_kill_mid_push_then_recovery(tmp_path):
    with running_sim(tmp_path, ADDRESS, real_time_factor=2.0) as sim:
        events, arm_states, truths = [], [], []
        sim.bus.subscribe(topics.EVENT, lambda m, k: events.append(m), service="robot")
        sim.bus.subscribe(topics.ARM_STATE, lambda m, k: arm_states.append(m))
        sim.bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
        rng = np.random.default_rng(2)
        with lab_service(sim, "robot", f'arm_host = "{ADDRESS}"') as robot:
            wait_for(lambda: arm_states, 10, "arm states")
            before = arm_states[-1].tcp_pose
            far = SE2Pose(x_m=0.0, y_m=-0.34, yaw_rad=0.0)  # the push would start beyond the table edge
            refused = sim.bus.query(
                topics.EXECUTE_PUSH,
                PushRequest(request_id="too-far", object_pose=far, push=sample_push(rng, FOOTPRINT, 0.03)),
                timeout_s=30,
            )
            assert not refused.ok and "outside the table's workspace" in refused.reason
            after = arm_states[-1].tcp_pose
            assert abs(after.z_m - before.z_m) < 1e-3 and abs(after.x_m - before.x_m) < 1e-3, "the arm did not move"

            answer: list[object] = []

            def push():
                try:
                    answer.append(
                        sim.bus.query(
                            topics.EXECUTE_PUSH,
                            PushRequest(
                                request_id="killed",
                                object_pose=truths[-1].pose,
                                push=sample_push(rng, FOOTPRINT, 0.03),
                            ),
                            timeout_s=15,
                        )
                    )
                except BusError as exc:
                    answer.append(exc)

            thread = threading.Thread(target=push)
            thread.start()
            wait_for(lambda: any(e.event == "push_started" for e in events), 30, "the push to start")
            os.kill(robot.pid, signal.SIGKILL)
            thread.join(20)
            assert answer and isinstance(answer[0], BusError), "the requester hears that nobody answered"
        with lab_service(sim, "robot", f'arm_host = "{ADDRESS}"'):
            again = sim.bus.query(
                topics.EXECUTE_PUSH,
                PushRequest(
                    request_id="after-restart", object_pose=truths[-1].pose, push=sample_push(rng, FOOTPRINT, 0.03)
                ),
                timeout_s=60,
            )
            assert again.ok, again.reason
        assert sim.proc.poll() is None, "the sim survived the client that died mid-push"


SIM_KILL_ADDRESS = "127.0.0.28"
PUSH_TIMEOUT_S = 20.0
RECONNECT_BOUND_S = 30.0  # a bound, not the figure (an idle host: back before the sim's first ready heartbeat)


def _push(bus, request_id, pose, rng):
    return bus.query(
        topics.EXECUTE_PUSH,
        PushRequest(request_id=request_id, object_pose=pose, push=sample_push(rng, FOOTPRINT, 0.03)),
        timeout_s=PUSH_TIMEOUT_S,
    )


def test_the_sim_killed_mid_push_fails_that_push_in_time_and_the_robot_pushes_again_once_it_is_back(tmp_path):
    """The robot reconnects by itself (retrying every reconnect_period_s): on an idle host before the restarted
    sim's first ready heartbeat, a push 3 s later succeeds; the wait for it is a bound for a loaded host (one took
    over 3 s to start its ur_rtde worker again), and the figure is printed."""
    rng = np.random.default_rng(5)
    with running_sim(tmp_path, SIM_KILL_ADDRESS, real_time_factor=1.0) as sim:
        events, truths, answer = [], [], []
        sim.bus.subscribe(topics.EVENT, lambda m, k: events.append(m), service="robot")
        sim.bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
        with lab_service(sim, "robot", f'arm_host = "{SIM_KILL_ADDRESS}"'):
            wait_for(lambda: truths, 10, "the box pose")

            def push():
                try:
                    answer.append(_push(sim.bus, "in-flight", truths[-1].pose, rng))
                except BusError as exc:
                    answer.append(exc)
                answer.append(time.monotonic())

            thread = threading.Thread(target=push)
            thread.start()
            wait_for(lambda: any(e.event == "push_started" for e in events), 30, "the push to start")
            killed_at = time.monotonic()
            os.kill(sim.proc.pid, signal.SIGKILL)
            sim.proc.wait(10)
            thread.join(PUSH_TIMEOUT_S + 5)
            result, answered_at = answer
            assert isinstance(result, PushResult), f"the push was answered, not left to time out: {result}"
            assert not result.ok and result.reason, result
            assert answered_at - killed_at < PUSH_TIMEOUT_S
            wait_for(lambda: any(e.event == "arm_lost" for e in events), 10, "the robot to say the arm is lost")

            truths.clear()
            with service_process(Path(sim.lab.source), sim.bus, "sim", tmp_path / "sim-again.log"):
                back_at = time.monotonic()
                wait_for(lambda: any(e.event == "arm_back" for e in events), RECONNECT_BOUND_S, "the robot back")
                reconnected_s = time.monotonic() - back_at
                wait_for(lambda: truths, 10, "the box pose from the restarted sim")
                threading.Event().wait(max(0.0, back_at + 3.0 - time.monotonic()))  # 3 s after, or once back
                again = _push(sim.bus, "after-the-sim-is-back", truths[-1].pose, rng)
                assert again.ok, again.reason
    print(
        f"in-flight push answered {answered_at - killed_at:.2f} s after the kill ({result.reason}); "
        f"arm reconnected {reconnected_s:.2f} s after the sim was back"
    )
