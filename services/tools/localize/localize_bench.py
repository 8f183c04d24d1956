"""Localisation accuracy against the sim's ground truth under its default errors (thesis 4.2's comparison),
and detection rate of each detector backend on rendered 640x480 frames. Runs the cell in-process."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose, wrap_angle
from services.camera import calibration
from services.camera.calibrate_command import board_poses
from services.camera.config import CameraServiceConfig
from services.camera.localization import box_from_tag
from services.camera.tag_detectors import make_detector
from services.camera.tag_localizer import TagLocalizer, camera_model

if TYPE_CHECKING:
    from services.sim.rendered_cell import RenderedCell


BASELINE = "single tag PnP, nominal camera pose, factory intrinsics, no filter"
PIPELINE = "bundle + calibration + plane + filter (settled)"
CALIBRATION_VIEWS = 20


@dataclass
class ModeResult:
    name: str
    position_errors_m: list[float] = field(default_factory=list)
    yaw_errors_rad: list[float] = field(default_factory=list)
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    unsettled: int = 0  # poses tried without a (settled) estimate: failures, counted in every statistic

    def worst(self, n: int = 3) -> list[tuple[float, tuple[float, float, float]]]:
        return sorted(zip(self.position_errors_m, self.poses, strict=True), reverse=True)[:n]

    def stat(self, values: list[float], q: float) -> float:
        """The q-th percentile of `values` over every pose tried: a pose that never settled is a failure, an
        error larger than any (inf), not a pose left out. nan when nothing was tried."""
        every = [*values, *([math.inf] * self.unsettled)]
        return float(np.percentile(every, q, method="inverted_cdf")) if every else float("nan")

    def errors_with_failures(self) -> list[float]:
        """Position errors of every pose tried, inf for each one that never settled."""
        return [*self.position_errors_m, *([math.inf] * self.unsettled)]

    def add(self, estimate: SE2Pose, truth: SE2Pose) -> None:
        self.position_errors_m.append(math.hypot(estimate.x_m - truth.x_m, estimate.y_m - truth.y_m))
        self.yaw_errors_rad.append(abs(wrap_angle(estimate.yaw_rad - truth.yaw_rad)))
        self.poses.append(truth.as_tuple())


@dataclass
class DetectorRate:
    name: str
    frames_per_s: float
    tags_found_mean: float


def _calibrate(rc: RenderedCell, cell: CellConfig, size_px: tuple[int, int]) -> calibration.CalibrationResult:
    """pushlab calibrate's procedure in-process: the chessboard at CALIBRATION_VIEWS poses, calibrateCamera."""
    views = []
    for position, rotation in board_poses(cell.camera, CALIBRATION_VIEWS):
        rc.show_board(position, rotation)
        rgb, _ = rc.rgb_frame()
        corners = calibration.find_board(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        if corners is not None:
            views.append(corners)
    rc.hide_board()
    return calibration.calibrate(views, size_px)


def _one_pose(
    rc: RenderedCell, truth: SE2Pose, pipeline: TagLocalizer, baseline: TagLocalizer, frames_per_pose: int,
    results: dict[str, ModeResult], gray_frames: list[np.ndarray],
) -> None:  # fmt: skip
    """Frames until the pipeline settles (as the localize query does, bounded); the baseline on the first one."""
    pipeline.restart_settling()
    out = None
    for f in range(frames_per_pose * 2):
        rgb, intr = rc.rgb_frame()
        gray_frames.append(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        out = pipeline.process(rgb, intr)
        if f == 0:  # one frame, one tag, no constraint, no filter
            dets = [d for d in baseline.detector.detect(gray_frames[-1]) if d.tag_id == baseline.layout.box_tag_id]
            if dets:
                est = box_from_tag(dets[0], camera_model(intr), baseline.camera_pose, baseline.layout)
                results[BASELINE].add(est.pose, truth)
            else:
                results[BASELINE].unsettled += 1  # no estimate: a failure of the baseline, counted
        if out is not None and out.settled and f + 1 >= frames_per_pose:
            break
    if out is not None and out.settled:
        results[PIPELINE].add(out.filtered, truth)
    else:
        results[PIPELINE].unsettled += 1


def _detector_rates(gray_frames: list[np.ndarray]) -> list[DetectorRate]:
    rates = []
    for name in ("opencv", "opencv_refined", "pupil"):
        detector = make_detector(name)
        t0 = time.perf_counter()
        found = [len(detector.detect(g)) for g in gray_frames]
        rates.append(DetectorRate(name, len(gray_frames) / (time.perf_counter() - t0), float(np.mean(found))))
    return rates


def run_localize_bench(
    poses: int, frames_per_pose: int, progress: Callable[[str], None] = print
) -> tuple[list[ModeResult], list[DetectorRate], dict[str, float]]:
    from services.sim.cell_errors import draw_errors
    from services.sim.config import SimConfig
    from services.sim.rendered_cell import rendered_cell

    cell, sim, cam_cfg = CellConfig(), SimConfig(), CameraServiceConfig()
    results = {name: ModeResult(name) for name in (BASELINE, PIPELINE)}
    gray_frames: list[np.ndarray] = []
    with rendered_cell(cell, sim, draw_errors(sim.errors)) as rc:
        progress(f"calibrating the camera from {CALIBRATION_VIEWS} board views")
        calibrated = _calibrate(rc, cell, (sim.camera.width_px, sim.camera.height_px))
        detector = make_detector(cam_cfg.detector, cam_cfg.pupil_quad_decimate_ratio)
        pipeline = TagLocalizer(cam_cfg, cell, detector, calibrated.intrinsics)
        # the baseline: each frame's own factory intrinsics, the nominal camera mounting
        baseline = TagLocalizer(CameraServiceConfig(use_bundle=False), cell, detector, None)
        rng = np.random.default_rng(1)
        for i in range(poses):
            pose = SE2Pose.of(rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.12), rng.uniform(-math.pi, math.pi))
            _one_pose(rc, rc.reset_box(pose), pipeline, baseline, frames_per_pose, results, gray_frames)
            if (i + 1) % 10 == 0:
                progress(f"{i + 1}/{poses} box poses")
    c = calibrated.intrinsics
    calib = {
        "fx_px": c.fx_px,
        "fy_px": c.fy_px,
        "cx_px": c.cx_px,
        "cy_px": c.cy_px,
        "rms_px": calibrated.rms_reprojection_px,
        "views": calibrated.views_used,
    }
    return list(results.values()), _detector_rates(gray_frames), calib
