"""The simulated cell in this process with its camera, for benchmarks that need frames without the bus: put the
box and the calibration board somewhere, take a frame (the same renderer, lens model and noise as the service)."""

from __future__ import annotations

import contextlib
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lab_config.cell import CellConfig
from protocols.messages import CameraFrameHeader, CameraIntrinsics
from protocols.se2 import SE2Pose
from services.sim.cell_errors import CellErrors
from services.sim.config import SimConfig

RENDER_TIMEOUT_S = 30.0


class RenderedCell:
    def __init__(self, cell: CellConfig, sim: SimConfig, errors: CellErrors, assets: Path) -> None:
        from services.sim.camera_renderer import CameraRenderer
        from services.sim.physics import CellPhysics

        self.physics = CellPhysics(cell, sim, errors, assets)
        self._frames: list[tuple[CameraFrameHeader, bytes]] = []
        self.renderer = CameraRenderer(sim, self.physics.model, lambda h, d: self._frames.append((h, d)))

    def frame(self) -> tuple[CameraFrameHeader, bytes]:
        """Render the cell as it is now: the frame's header and encoded image, as the service publishes them."""
        done = threading.Event()
        self.renderer.request(self.physics.data, time.time_ns(), done)
        if not done.wait(RENDER_TIMEOUT_S):
            raise TimeoutError(f"no frame within {RENDER_TIMEOUT_S:g} s")
        return self._frames.pop()

    def rgb_frame(self) -> tuple[np.ndarray, CameraIntrinsics]:
        """A frame decoded to RGB pixels, with the intrinsics the camera reports."""
        from protocols.frame_pixels import frame_pixels

        header, data = self.frame()
        return frame_pixels(header, data), header.intrinsics

    def reset_box(self, pose: SE2Pose) -> SE2Pose:
        self.physics.reset_box(pose)
        return self.physics.box_pose()

    def show_board(self, position_m: np.ndarray, rotation_rad: np.ndarray) -> None:
        """Hold the calibration chessboard at a pose (a rotation vector), or put it away with `hide_board`."""
        import mujoco

        quat = np.zeros(4)
        angle = float(np.linalg.norm(rotation_rad))
        mujoco.mju_axisAngle2Quat(quat, np.asarray(rotation_rad) / (angle or 1.0), angle)
        self.physics.data.mocap_pos[0], self.physics.data.mocap_quat[0] = position_m, quat

    def hide_board(self) -> None:
        self.physics.data.mocap_pos[0] = (0.0, 0.0, -2.0)


@contextlib.contextmanager
def rendered_cell(cell: CellConfig, sim: SimConfig, errors: CellErrors) -> Iterator[RenderedCell]:
    with tempfile.TemporaryDirectory(prefix="pushlab-cell-") as assets:
        rc = RenderedCell(cell, sim, errors, Path(assets))
        rc.renderer.start()
        try:
            yield rc
        finally:
            rc.renderer.close()
