"""`pushlab calibrate`: intrinsic calibration of the lab camera (thesis 4.2 step 1). The sim's simulated person
holds the chessboard at poses around the camera's view; each view is rendered, its corners found, and OpenCV's
calibrateCamera turns them into intrinsics and distortion, saved for the camera service."""

from __future__ import annotations

import threading
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.progress import track

from lab_config import LabConfig
from lab_config.cell import CameraMountConfig
from protocols import topics
from protocols.frame_pixels import frame_pixels
from protocols.messages import BoardPlacement, CameraFrameHeader, FrameRequest
from services.camera import calibration
from services.camera.localization import nominal_camera_pose
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE


def board_poses(mount: CameraMountConfig, count: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board positions in front of the camera (0.45-0.8 m away, spread over the view) facing it, tilted up to
    ~0.5 rad: the variety a person waving a board gives calibrateCamera."""
    cam = nominal_camera_pose(mount)
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(count):
        distance = rng.uniform(0.45, 0.8)
        offset = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), distance])
        position = cam.position_m + cam.rotation @ offset
        # board z towards the camera, x along the camera's x, then a random tilt
        facing = cam.rotation @ np.diag([1.0, -1.0, -1.0])
        tilt, _ = cv2.Rodrigues(np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)]))
        rvec, _ = cv2.Rodrigues(facing @ tilt)
        poses.append((position, rvec.ravel()))
    return poses


def run_calibration(lab: LabConfig, out: Path, views: int, console: Console, connect: str | None = None) -> int:
    frames: dict[int, tuple[CameraFrameHeader, bytes]] = {}
    arrived = threading.Condition()

    def on_frame(header: CameraFrameHeader, data: bytes, key: str) -> None:
        with arrived:
            frames[header.seq] = (header, data)
            arrived.notify_all()

    endpoint = connect or lab.bus.hub_endpoint
    found: list[np.ndarray] = []
    size = (0, 0)
    bus = lab_client(lab, "calibrate", OPERATOR_ROLE, connect=endpoint).open(retry_for_s=10)
    with bus:
        bus.subscribe_frames(topics.CAMERA_FRAME, on_frame)
        try:
            for position, rotation in track(
                board_poses(lab.cell.camera, views), description="board views", console=console
            ):
                bus.query(
                    topics.PLACE_BOARD,
                    BoardPlacement(visible=True, position_m=tuple(position), rotation_rad=tuple(rotation)),
                    timeout_s=10,
                )
                reply = bus.query(topics.RENDER_FRAME, FrameRequest(purpose="calibration"), timeout_s=30)
                seq = reply.seq
                with arrived:
                    arrived.wait_for(lambda: seq in frames, timeout=10)  # noqa: B023 - used at once
                    got = frames.pop(seq, None)
                if got is None:
                    continue
                header, data = got
                gray = cv2.cvtColor(frame_pixels(header, data), cv2.COLOR_RGB2GRAY)
                size = (gray.shape[1], gray.shape[0])
                corners = calibration.find_board(gray)
                if corners is not None:
                    found.append(corners)
        finally:
            bus.query(topics.PLACE_BOARD, BoardPlacement(visible=False), timeout_s=10)
    result = calibration.calibrate(found, size)
    calibration.save(result, out)
    i = result.intrinsics
    console.print(
        f"calibrated from {result.views_used} of {views} views, RMS reprojection "
        f"{result.rms_reprojection_px:.3f} px: fx {i.fx_px:.1f} fy {i.fy_px:.1f} cx {i.cx_px:.1f} "
        f"cy {i.cy_px:.1f} distortion {tuple(round(d, 4) for d in i.distortion)}; saved to {out}"
    )
    return 0
