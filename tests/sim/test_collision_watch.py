"""Collisions as the benches judge them: any part (box, pusher, arm) against obstacles or the table, and the box
leaving the table top, checked at every physics step; in the in-process cell a pusher that hits a wall stops the
arm (a protective stop, as the sim's controller does), the push fails and the arm is lifted clear.

The old bench cell watched box-obstacle contact alone, once per control period: a pusher driven into a wall was
neither counted nor stopped."""

from __future__ import annotations

import numpy as np
import pytest

from lab_config import load_lab_config
from lab_config.cell import ObstacleConfig
from protocols.messages import SE2Pose
from services.planner.push_controls import ControlMap
from services.tools.in_process_cell import ProtectiveStop, in_process_cell

LAB = load_lab_config()


def test_a_pusher_driven_into_a_wall_is_counted_stops_the_arm_and_fails_the_push() -> None:
    # a low wall along the box's -y face, where the pusher comes down to Start for a push from that side
    wall = ObstacleConfig(vertices_m=((-0.12, -0.125), (0.12, -0.125), (0.12, -0.095), (-0.12, -0.095)), height_m=0.06)
    cell_cfg = LAB.cell.model_copy(update={"obstacles": (wall,)})
    with in_process_cell(LAB, cell_cfg) as cell:
        box = cell.start_run(SE2Pose.of(0.0, 0.0, 0.0), seed=3)
        push = ControlMap(LAB.cell.box.footprint).push_spec(np.array([0.0, 0.5, 0.5]))  # from the -y side
        with pytest.raises(ProtectiveStop, match="pusher-obstacle"):
            cell.push(box, push)
        assert cell.collisions.counts["pusher-obstacle"] >= 1
        assert cell.collisions.steps_checked == cell.rendered.physics._steps  # every physics step, not each tick
        tip_z = cell.rendered.physics.contacts.pusher_tip_height_m()
        assert tip_z > 0.1, "lifted clear after the stop, as the robot service does"
        # released: a push from the free side goes ahead
        from_the_side = ControlMap(LAB.cell.box.footprint).push_spec(np.array([0.25, 0.5, 0.5]))
        cell.push(cell.true_pose(), from_the_side)
        assert cell.pushes_count == 1


def test_the_box_leaving_the_table_top_counts_as_a_table_edge_collision() -> None:
    with in_process_cell(LAB) as cell:
        cell.start_run(SE2Pose.of(0.0, 0.0, 0.0), seed=1)
        watch = cell.collisions
        watch.step()
        assert watch.total == 0
        hl = LAB.cell.table.length_m / 2
        cell.reset_box(SE2Pose.of(hl - 0.1, 0.0, 0.0))  # the box's far end 1.5 cm over the +x edge
        assert watch.step() == ("box-table edge",)
        assert watch.step() == ()  # one collision while it stays there, not one per step
        cell.reset_box(SE2Pose.of(hl - 0.2, 0.0, 0.6))  # turned, but inside
        watch.step()
        assert watch.counts == {"box-table edge": 1}


def test_a_contact_that_chatters_is_one_collision_a_later_one_another() -> None:
    """A box scraping along a wall goes in and out of contact step by step: one collision, not hundreds."""
    from services.sim.collision_watch import REJOIN_S

    with in_process_cell(LAB) as cell:
        cell.start_run(SE2Pose.of(0.0, 0.0, 0.0), seed=1)
        watch, edge = cell.collisions, LAB.cell.table.length_m / 2 - 0.1
        steps = round(REJOIN_S / cell.sim_cfg.physics_timestep_s)
        for i in range(10):  # in and out at every step
            cell.rendered.physics.data.qpos[cell.rendered.physics.box_qpos[0]] = edge if i % 2 == 0 else 0.0
            watch.step()
        assert watch.counts == {"box-table edge": 1}
        for _ in range(steps + 1):  # well inside for longer than REJOIN_S
            watch.step()
        cell.rendered.physics.data.qpos[cell.rendered.physics.box_qpos[0]] = edge
        watch.step()
        assert watch.counts == {"box-table edge": 2}
