"""Drawing exploration pushes (thesis 3.2.3, table 3.1): any push in the inner zone, only pushes heading for the
centre in the safety zone (rejections counted), none in the emergency zone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_config.cell import CellConfig, ZonesConfig
from protocols.messages import SE2Pose
from protocols.push_geometry import PROTOCOLS
from services.explorer.push_sampler import NoAcceptablePush, draw_push, table_direction_rad

CELL = CellConfig()
ZONES = CELL.zones


def test_the_inner_zone_takes_every_draw():
    rng = np.random.default_rng(0)
    for _ in range(200):
        zoned = draw_push(rng, CELL.box.footprint, 2, ZONES, SE2Pose.of(0.02, -0.03, 1.0), 100)
        assert zoned is not None and zoned.zone == "inner" and zoned.rejections == 0


@pytest.mark.parametrize("protocol", [1, 2])
def test_distances_follow_the_protocol(protocol):
    rng = np.random.default_rng(1)
    d = [
        draw_push(rng, CELL.box.footprint, protocol, ZONES, SE2Pose.of(0, 0, 0), 10).push.distance_m for _ in range(300)
    ]
    spec = PROTOCOLS[protocol].distance_m
    if isinstance(spec, tuple):
        assert spec[0] <= min(d) and max(d) <= spec[1] and np.std(d) > 0.005
    else:
        assert set(d) == {spec}


def test_the_safety_zone_takes_only_pushes_heading_for_the_centre_and_counts_the_rest():
    rng = np.random.default_rng(2)
    pose = SE2Pose.of(0.15, 0.05, 0.4)  # 0.158 m from the centre: safety zone
    rejections = []
    for _ in range(200):
        zoned = draw_push(rng, CELL.box.footprint, 2, ZONES, pose, 10_000)
        assert zoned.zone == "safety"
        heading = table_direction_rad(pose, zoned.push)
        to_centre = math.atan2(-pose.y_m, -pose.x_m)
        assert abs(math.remainder(heading - to_centre, 2 * math.pi)) <= ZONES.toward_centre_tolerance_rad + 1e-12
        rejections.append(zoned.rejections)
    assert 3 < np.mean(rejections) < 20  # 40 deg of 360 and the angle spread: about 1 in 9 passes


def test_the_emergency_zone_gets_no_push():
    assert draw_push(np.random.default_rng(3), CELL.box.footprint, 2, ZONES, SE2Pose.of(0.25, 0.0, 0.0), 10) is None


def test_a_tolerance_that_cannot_be_met_is_a_clear_error():
    zones = ZonesConfig(toward_centre_tolerance_rad=1e-9)
    with pytest.raises(NoAcceptablePush, match="refused 50 pushes in a row"):
        draw_push(np.random.default_rng(4), CELL.box.footprint, 2, zones, SE2Pose.of(0.15, 0.0, 0.0), 50)
