"""Camera bus wiring: frames in, object poses out (every frame with the box tag), settled poses on request."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from protocols import topics
from protocols.messages import CameraIntrinsics, LocalizeRequest, ObjectPose
from services.camera import calibration
from services.camera.config import CameraServiceConfig
from services.camera.frame_sources import BusFrameSource, FrameSource, OpenCvFrameSource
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
    intrinsics: CameraIntrinsics | None = None
    if config.calibration_file:
        intrinsics = calibration.load(Path(config.calibration_file))
        log.info("intrinsics from %s: %s", config.calibration_file, intrinsics)
    source: FrameSource
    if config.frame_source == "opencv":
        if intrinsics is None:
            raise ValueError("frame_source = opencv needs a calibration_file (run pushlab calibrate)")
        source = OpenCvFrameSource(config.opencv_device, intrinsics)
    else:
        source = BusFrameSource(node.bus)
    detector = make_detector(config.detector, config.pupil_quad_decimate_ratio)
    localizer = TagLocalizer(config, node.lab.cell, detector, intrinsics)
    lock = threading.Lock()
    latest: dict[str, ObjectPose] = {}
    fresh = threading.Condition(lock)
    poses = node.bus.publisher(topics.OBJECT_POSE)

    localizing = threading.Event()

    def localize(request: LocalizeRequest) -> ObjectPose:
        deadline = time.monotonic() + request.settle_timeout_s
        with lock:
            localizer.restart_settling()
            latest.clear()
        localizing.set()
        try:
            while time.monotonic() < deadline:
                source.trigger()
                with lock:
                    fresh.wait(timeout=min(RETRIGGER_S, max(deadline - time.monotonic(), 0.01)))
                    pose = latest.get("pose")
                    if pose is not None and pose.settled:
                        return pose
        finally:
            localizing.clear()
        why = (
            ""
            if localizer.placed or not config.use_bundle
            else (": the camera is not placed yet (the mount-plate bundle has not been seen with 2 or more tags)")
        )
        raise TimeoutError(f"no settled pose of {request.object_id} within {request.settle_timeout_s:g} s{why}")

    node.bus.serve(topics.LOCALIZE, localize, workers=1)
    node.ready(f"{config.frame_source} frames, {config.detector} detector")
    frames = skipped = 0
    live_period_s = 1.0 / config.live_rate_hz
    last_live_s = -live_period_s
    try:
        while not node.stop.is_set():
            frame = source.next_frame(FRAME_WAIT_S)
            if frame is None:
                continue
            if localizing.is_set():
                source.trigger()  # the next frame renders while this one is detected
            elif time.monotonic() - last_live_s < live_period_s:
                skipped += 1  # between localisations the live pose stream runs at live_rate_hz at most
                continue
            else:
                last_live_s = time.monotonic()
            frames += 1
            with lock:
                result = localizer.process(frame.rgb, frame.intrinsics)
                if result is None:
                    continue
                pose = ObjectPose(
                    stamp_ns=frame.stamp_ns,
                    object_id="box",
                    pose=result.filtered,
                    quality=result.quality,
                    settled=result.settled,
                    source="camera",
                )
                latest["pose"] = pose
                fresh.notify_all()
            poses.put(pose)
            node.set_health(
                "ok",
                f"{frames} frames ({skipped} skipped between localisations), bundle tags {result.bundle_tags}, "
                f"quality {result.quality:.2f}",
            )
    finally:
        source.close()
