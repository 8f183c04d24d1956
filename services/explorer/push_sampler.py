"""Drawing the next exploration push (thesis 3.2.3, table 3.1) for a box at a pose: the zone the box is in, and
rejection sampling in the safety zone (only pushes whose table-frame direction heads for the table centre within
the tolerance). Pure: numpy's generator in, a push out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lab_config.cell import ZonesConfig
from protocols.messages import PushSpec, SE2Pose
from protocols.messages.push import Zone
from protocols.push_geometry import Footprint, push_direction_rad, sample_protocol_push


@dataclass(frozen=True)
class ZonedPush:
    push: PushSpec
    zone: Zone
    rejections: int  # draws refused by the safety zone before this one


class NoAcceptablePush(RuntimeError):
    """The safety zone refused `max_rejections` draws in a row (a tolerance too narrow to meet)."""


def table_direction_rad(pose: SE2Pose, push: PushSpec) -> float:
    return pose.rotate_angle(push_direction_rad(push))


def draw_push(
    rng: np.random.Generator,
    footprint: Footprint,
    protocol: int,
    zones: ZonesConfig,
    pose: SE2Pose,
    max_rejections: int,
) -> ZonedPush | None:
    """The next push for a box at `pose`; None when the box is in the emergency zone (it must be put back)."""
    zone = zones.zone_of(pose.x_m, pose.y_m)
    if zone == "emergency":
        return None
    rejections = 0
    while True:
        push = sample_protocol_push(rng, footprint, protocol)
        if zone == "inner" or zones.heads_for_centre(pose.x_m, pose.y_m, table_direction_rad(pose, push)):
            return ZonedPush(push, zone, rejections)
        rejections += 1
        if rejections >= max_rejections:
            raise NoAcceptablePush(
                f"the safety zone refused {rejections} pushes in a row for the box at ({pose.x_m:.3f}, "
                f"{pose.y_m:.3f}) m (tolerance {zones.toward_centre_tolerance_rad:.3f} rad)"
            )
