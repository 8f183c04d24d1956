"""The real-world errors of one cell set-up (thesis 4.2, 5.1), drawn once from the config's seed. Pure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.sim.config import ErrorConfig


@dataclass(frozen=True)
class CellErrors:
    camera_position_offset_m: tuple[float, float, float]
    camera_rotation_offset_rad: tuple[float, float, float]  # rotation vector applied to the nominal camera
    pusher_offset_m: tuple[float, float, float]  # where the tip really is, relative to its TCP model
    box_tag_offset_m: tuple[float, float]
    box_tag_yaw_rad: float
    bundle_tag_offsets_m: tuple[tuple[float, float], ...]


def draw_errors(cfg: ErrorConfig, bundle_count: int = 4) -> CellErrors:
    rng = np.random.default_rng(cfg.seed)

    def vec(std: float, n: int) -> tuple[float, ...]:
        return tuple(float(v) for v in rng.normal(0.0, std, n)) if std > 0 else (0.0,) * n

    return CellErrors(
        camera_position_offset_m=vec(cfg.camera_offset_position_std_m, 3),  # type: ignore[arg-type]
        camera_rotation_offset_rad=vec(cfg.camera_offset_rotation_std_rad, 3),  # type: ignore[arg-type]
        pusher_offset_m=vec(cfg.pusher_offset_std_m, 3),  # type: ignore[arg-type]
        box_tag_offset_m=vec(cfg.tag_position_error_std_m, 2),  # type: ignore[arg-type]
        box_tag_yaw_rad=vec(cfg.tag_rotation_error_std_rad, 1)[0],
        bundle_tag_offsets_m=tuple(vec(cfg.bundle_tag_position_error_std_m, 2) for _ in range(bundle_count)),  # type: ignore[misc]
    )


def no_errors() -> CellErrors:
    return CellErrors((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0, 0.0), 0.0, ((0.0, 0.0),) * 4)
