"""AprilTag 36h11 detectors behind one interface. Corners always come back in OpenCV's order for a tag seen
upright: top-left, top-right, bottom-right, bottom-left (in the tag's own frame: (-,+), (+,+), (+,-), (-,-))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np


@dataclass(frozen=True)
class TagDetection:
    tag_id: int
    corners_px: np.ndarray  # (4, 2) float64


class TagDetector(Protocol):
    name: str

    def detect(self, gray: np.ndarray) -> list[TagDetection]: ...


class OpenCvAprilTagDetector:
    """OpenCV's ArUco module with its AprilTag 36h11 dictionary; `refine` = CORNER_REFINE_APRILTAG."""

    #: CORNER_REFINE_APRILTAG returns pixel-corner coordinates (+0.5 px, measured like pupil's); the default
    #: contour corners are already pixel-centre based
    REFINED_OFFSET_PX = -0.5

    def __init__(self, refine: bool) -> None:
        params = cv2.aruco.DetectorParameters()
        self._offset = self.REFINED_OFFSET_PX if refine else 0.0
        if refine:
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
        self.name = "opencv_refined" if refine else "opencv"
        self._detector = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params
        )

    def detect(self, gray: np.ndarray) -> list[TagDetection]:
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is None:
            return []
        return [
            TagDetection(int(i), np.asarray(c, dtype=float).reshape(4, 2) + self._offset)
            for c, i in zip(corners, ids.ravel(), strict=True)
        ]


class PupilAprilTagDetector:
    """The AprilTag 3 library (pupil-apriltags). Its corners start top-right and run the other way round, and
    sit on pixel corners where OpenCV uses pixel centres: both are converted here."""

    _TO_OPENCV_ORDER = (1, 0, 3, 2)
    #: measured on rendered frames against projected ground truth: +0.5 px in x and y (pixel-corner origin)
    PIXEL_CENTRE_OFFSET_PX = -0.5

    def __init__(self, threads: int = 1, quad_decimate: float = 2.0) -> None:
        import pupil_apriltags

        self.name = "pupil"
        self._detector = pupil_apriltags.Detector(
            families="tag36h11", nthreads=threads, quad_decimate=quad_decimate, refine_edges=True
        )

    def __del__(self) -> None:
        # pupil-apriltags 1.0.4's Detector.__del__ segfaults destroying its tag families (seen in
        # `pushlab bench localize`); skip it: the few kB are released with the process
        detector = getattr(self, "_detector", None)
        if detector is not None:
            detector.tag_detector_ptr = None

    def detect(self, gray: np.ndarray) -> list[TagDetection]:
        out = []
        for det in self._detector.detect(gray):
            corners = np.asarray(det.corners, dtype=float)[list(self._TO_OPENCV_ORDER)] + self.PIXEL_CENTRE_OFFSET_PX
            out.append(TagDetection(int(det.tag_id), corners))
        return out


def make_detector(name: str, pupil_quad_decimate: float = 2.0) -> TagDetector:
    if name == "pupil":
        return PupilAprilTagDetector(quad_decimate=pupil_quad_decimate)
    return OpenCvAprilTagDetector(refine=name == "opencv_refined")
