"""Pushing is physically faithful, not just stable (shared/reference/mujoco-pushing-facts.md): a centre push
translates, mirrored pushes mirror, a weighted corner turns the box away from it. Pushed by the simulated arm
itself (in-process, no protocol), with the cell's set-up errors switched off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim import ur_kinematics as kin
from services.sim.cell_errors import no_errors
from services.sim.config import BoxConfig, SimConfig
from services.sim.motion import LinearMove
from services.sim.physics import CellPhysics
from services.sim.scripted_push import InProcessArm, TablePush
from services.sim.world_xml import robot_base_in_table, tcp_offset

BOX_Y_M = -0.05


def _cell(tmp_path, box: BoxConfig) -> tuple[SimConfig, CellPhysics, InProcessArm]:
    cfg = SimConfig(box=box)
    physics = CellPhysics(cfg, no_errors(), tmp_path)
    return cfg, physics, InProcessArm(physics, kin.UR5, np.array(tcp_offset(cfg)), robot_base_in_table(cfg))


def _push(tmp_path, variant: str, offset_m: float):
    cfg, physics, arm = _cell(tmp_path, BoxConfig(variant=variant, start_y_m=BOX_Y_M))
    # pusher centre touches the long side (y = BOX_Y - width/2) at x = offset, then travels 3 cm
    face_y = BOX_Y_M - cfg.box.width_m / 2 - cfg.pusher_radius_m
    before, after = arm.push(TablePush(offset_m, face_y, math.pi / 2, distance_m=0.03))
    assert arm.contact_seen
    assert physics.warning_counts() == {}
    assert physics.arm_collisions() == []
    return before, after


def test_centre_push_translates_straight(tmp_path):
    before, after = _push(tmp_path, "A", 0.0)
    assert 0.028 < after.y_m - before.y_m < 0.031
    assert abs(after.x_m - before.x_m) < 0.0002
    assert abs(math.degrees(after.yaw_rad - before.yaw_rad)) < 0.05


def test_mirrored_pushes_mirror_and_match_the_quasi_static_reference(tmp_path):
    _, plus = _push(tmp_path, "A", 0.05)
    _, minus = _push(tmp_path, "A", -0.05)
    yaw_plus, yaw_minus = math.degrees(plus.yaw_rad), math.degrees(minus.yaw_rad)
    assert yaw_plus > 3.0
    assert abs(yaw_plus + yaw_minus) < 0.02 * yaw_plus
    assert abs(plus.x_m + minus.x_m) < 0.0005
    # facts sheet: +5 cm off-centre, 3 cm after contact: 5.1 deg (rigid Coulomb reference); within 15 %
    assert 5.1 * 0.85 < yaw_plus < 5.1 * 1.15


def test_a_weighted_corner_turns_the_box_away_from_it(tmp_path):
    # object B: the block sits in the (+x, +y) corner; a centre push along +y pivots near the heavy end,
    # so the light (-x) end advances and the box turns clockwise (negative yaw)
    before, after = _push(tmp_path, "B", 0.0)
    assert math.degrees(after.yaw_rad - before.yaw_rad) < -3.0


def test_pushes_do_not_depend_on_the_box_orientation_in_the_world(tmp_path):
    """Elliptic cones: the same push in the box frame gives the same result at any world yaw."""
    cfg, _, arm = _cell(tmp_path, BoxConfig(start_y_m=BOX_Y_M, start_yaw_rad=math.radians(30)))
    yaw = math.radians(30)
    normal = np.array([-math.sin(yaw), math.cos(yaw)])  # box +y axis in the world
    along = np.array([math.cos(yaw), math.sin(yaw)])
    contact = np.array([0.0, BOX_Y_M]) - normal * (cfg.box.width_m / 2 + cfg.pusher_radius_m) + 0.05 * along
    before, after = arm.push(TablePush(contact[0], contact[1], yaw + math.pi / 2, distance_m=0.03))
    turned = math.degrees(after.yaw_rad - before.yaw_rad)
    assert 5.1 * 0.85 < turned < 5.1 * 1.15


def test_pusher_box_friction_is_low_across_the_edge(tmp_path):
    """The pair's first tangent is vertical for a horizontal normal, so friction[0] is the vertical one."""
    cfg, physics, arm = _cell(tmp_path, BoxConfig(start_y_m=BOX_Y_M))
    pair = physics.model.pair("pusher_box")
    assert pair.friction[0] == pytest.approx(cfg.box.pusher_vertical_friction_ratio)
    assert pair.friction[1] == pytest.approx(cfg.box.pusher_friction_ratio)
    face_y = BOX_Y_M - cfg.box.width_m / 2 - cfg.pusher_radius_m
    above, start, target, _ = TablePush(0.0, face_y, math.pi / 2).waypoints_table()
    arm.move_l(above, 0.25, 1.0)
    arm.move_l(start, 0.25, 1.0)
    goal = np.array([*(target - np.array(arm.base_offset_m)), 0, math.pi, 0])
    arm.arm.start(LinearMove(arm.arm.dh, arm.arm.tcp, arm.arm.q, goal, 0.02, 1.0, arm.arm.limit_rad))
    frames = []
    while arm.arm.busy:
        arm.step_once()
        d = physics.data
        for c in d.contact[: d.ncon]:
            if {int(c.geom1), int(c.geom2)} == {physics.pusher_geom, physics.box_geom}:
                frames.append(np.array(c.frame).reshape(3, 3))
    assert frames, "the pusher touched the box"
    normal, tangent1 = frames[-1][0], frames[-1][1]
    assert abs(normal[2]) < 0.05 and abs(abs(tangent1[2]) - 1.0) < 0.05
