"""Camera bus wiring: frames in, object poses out (every frame with the box tag), settled poses on request. Three
steps: open the frame source, serve localisations (`PoseBoard`), publish poses from frames until stopped."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from protocols import topics
from protocols.bus import Bus
from protocols.messages import CameraIntrinsics, LocalizeRequest, ObjectPose
from services.camera import calibration
from services.camera.config import CameraServiceConfig
from services.camera.frame_sources import BusFrameSource, FrameSource, OpenCvFrameSource
from services.camera.live_rate import LiveRate
from services.camera.tag_detectors import make_detector
from services.camera.tag_localizer import TagLocalizer
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.camera")
FRAME_WAIT_S = 0.5
#: while localising, trigger again when no frame with the box came this long after the last (a frame takes ~20 ms;
#: a trigger can be lost to one still in flight from before the request)
RETRIGGER_S = 0.1


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, CameraServiceConfig)
    intrinsics = calibration.load(Path(config.calibration_file)) if config.calibration_file else None
    if intrinsics is not None:
        log.info("intrinsics from %s: %s", config.calibration_file, intrinsics)
    source = open_source(config, node.bus, intrinsics)
    try:
        detector = make_detector(config.detector, config.pupil_quad_decimate_ratio)
        board = PoseBoard(TagLocalizer(config, node.lab.cell, detector, intrinsics), source, config.use_bundle)
        node.bus.serve(topics.LOCALIZE, board.localize, workers=1)
        node.ready(f"{config.frame_source} frames, {config.detector} detector")
        publish_poses(node, source, board, LiveRate(1.0 / config.live_rate_hz))
    finally:
        source.close()


def open_source(config: CameraServiceConfig, bus: Bus, intrinsics: CameraIntrinsics | None) -> FrameSource:
    """Frames from a real camera through OpenCV (it needs its calibration) or from the lab bus (the sim)."""
    if config.frame_source == "opencv":
        if intrinsics is None:
            raise ValueError("frame_source = opencv needs a calibration_file (run pushlab calibrate)")
        return OpenCvFrameSource(config.opencv_device, intrinsics)
    return BusFrameSource(bus)


class PoseBoard:
    """The localiser's latest pose, shared by the frame loop (which writes it) and localisation requests (which
    wait for a settled one, triggering frames as they go)."""

    def __init__(self, localizer: TagLocalizer, source: FrameSource, use_bundle: bool) -> None:
        self.localizer, self.source, self.use_bundle = localizer, source, use_bundle
        self.lock = threading.Lock()
        self.fresh = threading.Condition(self.lock)
        self.latest: ObjectPose | None = None
        self.localizing = threading.Event()

    def localize(self, request: LocalizeRequest) -> ObjectPose:
        deadline = time.monotonic() + request.settle_timeout_s
        with self.lock:
            self.localizer.restart_settling()
            self.latest = None
        self.localizing.set()
        try:
            while time.monotonic() < deadline:
                self.source.trigger()
                with self.lock:
                    self.fresh.wait(timeout=min(RETRIGGER_S, max(deadline - time.monotonic(), 0.01)))
                    pose = self.latest
                    if pose is not None and pose.settled:
                        return pose
        finally:
            self.localizing.clear()
        why = (
            ""
            if self.localizer.placed or not self.use_bundle
            else ": the camera is not placed yet (the mount-plate bundle has not been seen with 2 or more tags)"
        )
        raise TimeoutError(f"no settled pose of {request.object_id} within {request.settle_timeout_s:g} s{why}")


def publish_poses(node: ServiceNode, source: FrameSource, board: PoseBoard, live: LiveRate) -> None:
    """Each frame through the localiser (while localising, every frame, the next one triggered at once; between
    localisations at the live rate); every pose with the box on object_pose."""
    poses = node.bus.publisher(topics.OBJECT_POSE)
    while not node.stop.is_set():
        frame = source.next_frame(FRAME_WAIT_S)
        if frame is None:
            continue
        if board.localizing.is_set():
            source.trigger()  # the next frame renders while this one is detected
            live.count_forced()
        elif not live.take(time.monotonic()):
            continue
        with board.lock:
            result = board.localizer.process(frame.rgb, frame.intrinsics)
            if result is None:
                continue
            pose = ObjectPose(
                stamp_ns=frame.stamp_ns, object_id="box", pose=result.filtered, quality=result.quality,
                settled=result.settled, source="camera",
            )  # fmt: skip
            board.latest = pose
            board.fresh.notify_all()
        poses.put(pose)
        node.set_health(
            "ok",
            f"{live.taken} frames ({live.skipped} skipped between localisations), bundle tags {result.bundle_tags}, "
            f"quality {result.quality:.2f}",
        )
