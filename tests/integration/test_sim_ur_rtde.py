"""The unmodified ur_rtde 1.6.5 client drives the simulated UR5 over loopback, as it would a real one."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rtde_control
from dashboard_client import DashboardClient

from tests.helpers import wait_for
from tests.sim_process import sim_and_client_fixtures

ADDRESS = "127.0.0.21"
#: a bound for waits that end as soon as their condition holds (milliseconds on an idle host), not an expected time
BOUND_S = 10.0
TOOL = [0.0, 0.0, 0.192, 0.0, 0.0, 0.0]  # pusher tip centre: 0.2 m stick minus its 8 mm radius


sim, clients = sim_and_client_fixtures(ADDRESS, TOOL)


def _close(a, b, tol):
    return float(np.max(np.abs(np.array(a) - np.array(b)))) <= tol


def _same_pose(a, b, tol_m, tol_rad):
    """Positions within `tol_m`, orientations (rotation-matrix entries) within `tol_rad`. Orientation is compared
    as matrices: near pi (a tool pointing down) the rotation vector's own components are a poor measure."""
    from services.sim.ur_kinematics import rotvec_to_matrix

    rot_a, rot_b = rotvec_to_matrix(tuple(a[3:])), rotvec_to_matrix(tuple(b[3:]))
    return _close(a[:3], b[:3], tol_m) and float(np.max(np.abs(rot_a - rot_b))) <= tol_rad


def test_state_reads_match_the_controller(sim, clients):
    receive, control = clients
    assert receive.getRobotMode() == 7  # RUNNING
    assert receive.getSafetyMode() == 1  # NORMAL
    assert not receive.isProtectiveStopped()
    assert control.isProgramRunning()
    q = receive.getActualQ()
    assert _close(q, [math.pi / 2, -1.9, 1.9, -1.57, -1.5708, 0.0], 0.01)
    wait_for(
        lambda: _close(receive.getActualTCPPose(), control.getForwardKinematics(), 1e-6),
        5,
        "TCP pose equal to controller FK",
    )
    t0 = receive.getTimestamp()
    wait_for(lambda: receive.getTimestamp() > t0, BOUND_S, "the controller clock to advance")
    assert control.getTCPOffset() == pytest.approx(TOOL)


def test_movej_and_movel_reach_their_targets(clients):
    receive, control = clients
    home = receive.getActualQ()
    target_q = list(home)
    target_q[0] += 0.3
    target_q[5] -= 0.4
    assert control.moveJ(target_q, 1.0, 1.4)
    wait_for(lambda: _close(receive.getActualQ(), target_q, 0.001), BOUND_S, "joints within 1 mrad")
    assert _close(receive.getActualQ(), target_q, 0.01)
    start = receive.getActualTCPPose()
    goal = list(start)
    goal[0] += 0.08
    goal[1] -= 0.05
    goal[2] -= 0.1
    assert control.moveL(goal, 0.25, 1.2)
    wait_for(lambda: _close(receive.getActualTCPPose()[:3], goal[:3], 0.0005), BOUND_S, "TCP within 0.5 mm")
    assert _close(receive.getActualTCPPose()[:3], goal[:3], 0.001)
    assert control.moveJ(home, 1.0, 1.4)


def test_an_async_movel_can_be_stopped_midway(clients):
    receive, control = clients
    start = receive.getActualTCPPose()
    goal = list(start)
    goal[1] -= 0.2
    assert control.moveL(goal, 0.05, 0.5, True)
    wait_for(lambda: control.getAsyncOperationProgress() >= 0, BOUND_S, "the async move to run")
    wait_for(lambda: receive.getActualTCPPose()[1] < start[1] - 0.03, BOUND_S, "3 cm of travel")
    control.stopL(2.0)
    wait_for(lambda: control.getAsyncOperationProgress() < 0, BOUND_S, "the async operation to end")
    wait_for(control.isSteady, BOUND_S, "the arm to stand still")
    stopped = receive.getActualTCPPose()[1]
    assert goal[1] + 0.05 < stopped < start[1] - 0.03, "stopped between start and goal"
    assert control.moveL(start, 0.25, 1.2)


def test_inverse_and_forward_kinematics_round_trip(clients):
    receive, control = clients
    pose = receive.getActualTCPPose()
    shifted = list(pose)
    shifted[0] += 0.05
    q = control.getInverseKinematics(shifted)
    assert len(q) == 6
    # 1e-5 rad: a fresh-clone CI run met a pose whose IK solution came back 1.7e-6 rad off (1e-6 failed there)
    assert _same_pose(control.getForwardKinematics(q, TOOL), shifted, 1e-6, 1e-5)
    assert control.getInverseKinematicsHasSolution(shifted)
    assert not control.getInverseKinematicsHasSolution([2.0, 0.0, 0.3, 0.0, math.pi, 0.0])  # 2 m away
    assert control.isJointsWithinSafetyLimits(q)
    assert not control.isJointsWithinSafetyLimits([0, 0, 0, 0, 0, 7.0])


def test_speedj_moves_and_speed_stop_stops(clients):
    receive, control = clients
    before = receive.getActualQ()[5]

    def turned() -> bool:  # a speed-control loop, as ur_rtde's example: its command each cycle
        control.speedJ([0, 0, 0, 0, 0, 0.3], 1.0, 0.008)
        return receive.getActualQ()[5] > before + 0.05

    wait_for(turned, BOUND_S, "wrist 3 to turn")
    control.speedStop(2.0)
    wait_for(control.isSteady, BOUND_S, "the arm to stop")
    q = receive.getActualQ()
    q[5] = before
    assert control.moveJ(q, 1.0, 1.4)


def test_a_protective_stop_is_reported_and_cleared(clients):
    receive, control = clients
    start = receive.getActualTCPPose()
    into_table = list(start)
    into_table[2] -= 0.5  # the pusher tip would end 25 cm below the table top
    assert not control.moveL(into_table, 0.25, 1.2)
    wait_for(receive.isProtectiveStopped, BOUND_S, "the protective stop to show in RTDE")
    assert receive.getSafetyMode() == 3
    assert not control.moveL(start, 0.25, 1.2), "commands are refused while protectively stopped"
    dashboard = DashboardClient(ADDRESS)
    dashboard.connect()
    assert "PROTECTIVE_STOP" in dashboard.safetymode()
    dashboard.unlockProtectiveStop()
    wait_for(lambda: receive.getSafetyMode() == 1, BOUND_S, "safety mode back to NORMAL")
    dashboard.disconnect()
    assert control.moveL(start, 0.25, 1.2)
    assert _close(receive.getActualTCPPose()[:3], start[:3], 0.001)


def test_a_second_controller_is_refused_while_the_first_holds_the_inputs(clients):
    with pytest.raises(RuntimeError, match="already in use"):
        rtde_control.RTDEControlInterface(ADDRESS)


def test_a_client_that_drops_and_reconnects_works_again(clients):
    receive, control = clients
    q = receive.getActualQ()
    control.disconnect()  # the script keeps running on the controller
    again = rtde_control.RTDEControlInterface(ADDRESS)  # finds it running: stops it and re-uploads
    try:
        assert again.isProgramRunning()
        target = list(q)
        target[0] -= 0.1
        assert again.moveJ(target, 1.0, 1.4)
        assert again.moveJ(q, 1.0, 1.4)
    finally:
        again.disconnect()
    assert control.reconnect()
    assert control.moveJ(q, 1.0, 1.4)
    receive.disconnect()
    assert receive.reconnect()
    wait_for(lambda: receive.getRobotMode() == 7, BOUND_S, "state after reconnecting")
