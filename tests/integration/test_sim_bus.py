"""The sim on the bus: frames on request with real AprilTags in them, ground truth on its evaluation key,
object resets counted, time at the configured real-time factor while RTDE keeps its wall-clock rate."""

from __future__ import annotations

import os
import signal
import threading
import time

import cv2
import numpy as np
import pytest
import rtde_receive

from protocols import topics
from protocols.messages import FrameRequest, ResetObjectRequest, SE2Pose
from services.runtime.bounded_wait import wait_until
from tests.helpers import wait_for
from tests.sim_process import running_sim

ADDRESS = "127.0.0.23"


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with running_sim(tmp_path_factory.mktemp("simbus"), ADDRESS, real_time_factor=3.0) as process:
        yield process


def test_a_requested_frame_arrives_with_its_intrinsics_and_shows_the_tags(sim):
    frames = []
    lock = threading.Lock()

    def on_frame(header, data, key):
        with lock:
            frames.append((header, data))

    sim.bus.subscribe_frames(topics.CAMERA_FRAME, on_frame)

    def requested_frame():  # ask until our subscription has reached the sim (frame_rate_hz = 0 there)
        reply = sim.bus.query(topics.RENDER_FRAME, FrameRequest(purpose="test"), timeout_s=20)

        def match() -> list:
            with lock:
                return [(h, d) for h, d in frames if h.seq == reply.seq]

        try:
            found = wait_until(match, 1.0, "the requested frame", period_s=0.01)
        except TimeoutError:
            return None
        return (reply, *found[0])

    reply, header, data = wait_for(requested_frame, 20, "the requested frame")
    assert header.stamp_ns == reply.frame_stamp_ns
    assert (header.width_px, header.height_px, header.encoding) == (640, 480, "jpeg")
    # the camera reports factory intrinsics: datasheet focal length, centred principal point, no distortion
    assert header.intrinsics.fx_px == 600.0 and header.intrinsics.cx_px == 320.0
    assert header.intrinsics.distortion == (0.0,) * 5
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert image.shape == (480, 640)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11))
    _, ids, _ = detector.detectMarkers(image)
    assert ids is not None and 0 in ids.ravel(), "the box tag is visible"
    assert len(set(ids.ravel()) & {1, 2, 3, 4}) >= 2, "mount-plate bundle tags are visible"


def test_ground_truth_stays_on_its_evaluation_key_and_resets_are_counted(sim):
    truths = []
    sim.bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: truths.append(m))
    wait_for(lambda: truths, 5, "ground truth")
    assert truths[-1].source == "ground_truth" and truths[-1].quality == 1.0
    events = []
    sim.bus.subscribe(topics.EVENT, lambda m, k: events.append(m), service="sim")
    wait_for(
        lambda: (
            sim.bus.query(topics.RESET_OBJECT, ResetObjectRequest(reason="until the event is seen"), timeout_s=10)
            and [e for e in events if e.event == "object_reset"]
        ),
        10,
        "reset events to reach this subscriber",
    )
    first = sim.bus.query(
        topics.RESET_OBJECT,
        ResetObjectRequest(pose=SE2Pose(x_m=0.1, y_m=-0.05, yaw_rad=0.5), reason="test"),
        timeout_s=10,
    )
    second = sim.bus.query(topics.RESET_OBJECT, ResetObjectRequest(), timeout_s=10)
    assert second.reset_count == first.reset_count + 1
    assert second.pose == SE2Pose(x_m=0.0, y_m=0.0, yaw_rad=0.0)
    wait_for(lambda: [e for e in events if e.event == "object_reset"], 5, "a reset event")
    truths.clear()
    wait_for(lambda: truths and abs(truths[-1].pose.x_m) < 1e-3, 5, "ground truth at the reset pose")


def _detail_figure(detail: str, name: str, unit: str) -> float:
    """A figure of the sim's heartbeat detail (`SimStatus.summary`): "t=12.3 s, rtf 2.98, behind 0.00 s, ..."."""
    head = name if name.endswith("=") else f"{name} "
    return float(detail.split(head)[1].split(f" {unit}")[0])


def test_sim_time_runs_at_the_real_time_factor_while_rtde_streams_at_wall_clock_rate(sim):
    beats = []
    sim.bus.subscribe(topics.HEARTBEAT, lambda m, k: beats.append(m), service="sim")
    wait_for(lambda: beats, 5, "a sim heartbeat")
    behind_before = _detail_figure(beats[-1].detail, "behind", "s")
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    try:
        t_sim0, t_wall0 = receive.getTimestamp(), time.monotonic()
        time.sleep(1.0)  # a measurement interval, not a wait for a condition
        ratio = (receive.getTimestamp() - t_sim0) / (time.monotonic() - t_wall0)
    finally:
        receive.disconnect()
    seen = len(beats)
    wait_for(lambda: len(beats) > seen, 5, "a sim heartbeat after the interval")
    detail = beats[-1].detail
    behind_s = _detail_figure(detail, "behind", "s") - behind_before
    assert ratio < 3.6, f"sim time ran {ratio:.2f}x wall time, the factor is 3"  # no catch-up burst (0.05 s at most)
    # as fast as asked unless the host was too slow for it: then the sim says how far it fell behind
    assert ratio > 2.4 or behind_s > 0.1, f"{ratio:.2f}x wall time and not behind ({detail})"
    gap_ms = _detail_figure(detail, "max RTDE gap", "ms")
    assert gap_ms < 500, f"the RTDE stream stalled: {detail}"


def test_a_stalled_sim_goes_on_at_its_pace_without_a_burst_and_says_how_far_it_fell_behind(sim):
    """A second's stall of the host (SIGSTOP): the sim goes on at 3x from where it is, it does not run the lost
    three sim seconds flat out, and its heartbeat counts the second as behind."""
    beats: list[tuple[float, str]] = []
    sim.bus.subscribe(topics.HEARTBEAT, lambda m, k: beats.append((time.monotonic(), m.detail)), service="sim")
    wait_for(lambda: beats, 5, "a sim heartbeat")
    behind_before = _detail_figure(beats[-1][1], "behind", "s")
    os.kill(sim.proc.pid, signal.SIGSTOP)
    try:
        time.sleep(1.0)  # the stall itself, not a wait for a condition
    finally:
        os.kill(sim.proc.pid, signal.SIGCONT)
    resumed = time.monotonic()
    wait_for(lambda: beats[-1][0] > resumed, 5, "a sim heartbeat after the stall")
    first = beats[-1]
    wait_for(lambda: beats[-1][0] > first[0] + 2.0, 10, "sim heartbeats 2 s apart")
    last = beats[-1]
    sim_s = _detail_figure(last[1], "t=", "s") - _detail_figure(first[1], "t=", "s")
    ratio = sim_s / (last[0] - first[0])
    assert ratio < 3.6, f"sim time ran {ratio:.2f}x wall time after the stall: a catch-up burst"
    assert _detail_figure(last[1], "behind", "s") - behind_before > 0.8, last[1]
