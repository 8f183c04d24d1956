"""AprilTag 36h11 images (OpenCV's dictionary) as the sim glues them on: black code, one white cell around."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

CELLS = 8  # 36h11: 6x6 data bits + a 1-cell black border
WHITE_CELLS = 1  # white quiet zone around the black square, in cells


def tag_image(tag_id: int, cell_px: int = 16) -> np.ndarray:
    """RGB image of the tag with its white margin; the black square spans the inner CELLS cells."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    code = cv2.aruco.generateImageMarker(dictionary, tag_id, CELLS * cell_px)
    pad = WHITE_CELLS * cell_px
    framed = cv2.copyMakeBorder(code, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(framed, cv2.COLOR_GRAY2RGB)


def outer_size_m(black_size_m: float) -> float:
    """Edge of the printed square including the white margin."""
    return black_size_m * (CELLS + 2 * WHITE_CELLS) / CELLS


def write_tag_png(directory: Path, tag_id: int) -> Path:
    path = directory / f"tag36h11_{tag_id}.png"
    if not path.exists():
        cv2.imwrite(str(path), cv2.cvtColor(tag_image(tag_id), cv2.COLOR_RGB2BGR))
    return path


BOARD_SQUARES = (10, 7)  # 9 x 6 inner corners
BOARD_CELL_PX = 32


def write_chessboard_png(directory: Path) -> Path:
    """A chessboard with one white square of margin all round."""
    cols, rows = BOARD_SQUARES
    img = np.full(((rows + 2) * BOARD_CELL_PX, (cols + 2) * BOARD_CELL_PX), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                y, x = (r + 1) * BOARD_CELL_PX, (c + 1) * BOARD_CELL_PX
                img[y : y + BOARD_CELL_PX, x : x + BOARD_CELL_PX] = 0
    path = directory / "chessboard.png"
    cv2.imwrite(str(path), img)
    return path
