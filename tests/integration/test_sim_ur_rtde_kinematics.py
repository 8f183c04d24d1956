"""Kinematics with arguments and refused commands, through the unmodified ur_rtde 1.6.5 client."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from tests.helpers import wait_for
from tests.sim_process import sim_and_client_fixtures

ADDRESS = "127.0.0.30"
TOOL = [0.0, 0.0, 0.192, 0.0, 0.0, 0.0]
# bounds, not expected times: each wait returns as soon as what it waits on holds; a fresh-clone run on a host at
# load 17 (2 cores) took over 5 s to start the control script again
LOADED_WAIT_S = 30.0
HANG_S = 10.0  # far below ur_rtde's own give-up, far above a refusal's round trip on a loaded host
# UR5 (CB3) standard DH (Universal Robots' published table), written out here independently of the sim
D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)


def _pose_matrix(pose) -> np.ndarray:
    rv = np.array(pose[3:6], dtype=float)
    angle = np.linalg.norm(rv)
    k = rv / angle if angle > 0 else np.zeros(3)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = np.eye(4)
    t[:3, :3] = np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
    t[:3, 3] = pose[:3]
    return t


def _fk(q, tcp) -> np.ndarray:
    t = np.eye(4)
    for i in range(6):
        ct, st, ca, sa = math.cos(q[i]), math.sin(q[i]), math.cos(ALPHA[i]), math.sin(ALPHA[i])
        t = t @ np.array(
            [[ct, -st * ca, st * sa, A[i] * ct], [st, ct * ca, -ct * sa, A[i] * st], [0, sa, ca, D[i]], [0, 0, 0, 1]]
        )
    return t @ _pose_matrix(tcp)


def _same_pose(pose, t: np.ndarray, position_m: float = 1e-4, rotation_rad: float = 1e-4) -> bool:
    m = _pose_matrix(pose)
    turn = math.acos(max(-1.0, min(1.0, (np.trace(m[:3, :3].T @ t[:3, :3]) - 1) / 2)))
    return bool(np.linalg.norm(m[:3, 3] - t[:3, 3]) <= position_m and turn <= rotation_rad)


sim, clients = sim_and_client_fixtures(ADDRESS, TOOL)


def _random_q(rng: np.random.Generator, home) -> list[float]:
    return list(np.array(home) + rng.uniform(-0.6, 0.6, 6))


def test_forward_kinematics_with_arguments_for_200_random_joint_vectors(clients):
    receive, control = clients
    rng = np.random.default_rng(4)
    home = receive.getActualQ()
    other_tool = [0.01, -0.02, 0.15, 0.0, 0.1, 0.3]
    for _ in range(200):
        q = _random_q(rng, home)
        assert _same_pose(control.getForwardKinematics(q), _fk(q, TOOL))  # q alone: the active TCP
        assert _same_pose(control.getForwardKinematics(q, [0.0] * 6), _fk(q, TOOL))  # zero TCP = none given
        assert _same_pose(control.getForwardKinematics(q, other_tool), _fk(q, other_tool))
        back = control.getInverseKinematics(control.getForwardKinematics(q), q)
        assert len(back) == 6 and _same_pose(control.getForwardKinematics(q), _fk(back, TOOL))
    assert control.isProgramRunning()


def test_forward_kinematics_equals_the_tcp_pose_the_arm_reports_there(clients):
    receive, control = clients
    rng = np.random.default_rng(5)
    home = receive.getActualQ()
    for _ in range(3):
        q = list(np.array(home) + rng.uniform(-0.3, 0.3, 6))
        assert control.moveJ(q, 1.5, 3.0)
        wait_for(control.isSteady, LOADED_WAIT_S, "the arm to settle")
        actual = _settled(receive)  # standing still: the pose and the joints of two packages agree
        assert _same_pose(receive.getActualTCPPose(), _fk(actual, TOOL))
        assert _same_pose(control.getForwardKinematics(actual), _fk(actual, TOOL))
    assert control.moveJ(home, 1.5, 3.0)


def _settled(receive) -> list[float]:
    wait_for(lambda: max(abs(v) for v in receive.getActualQd()) < 1e-3, LOADED_WAIT_S, "the arm to stand still")
    return receive.getActualQ()


def _recover(control) -> None:
    assert not control.isProgramRunning()
    assert control.reuploadScript()
    wait_for(control.isProgramRunning, LOADED_WAIT_S, "the control script to run again")
    assert control.setTcp(TOOL)


@pytest.mark.parametrize(
    "call, why",
    [
        (lambda c, q: c.moveJ([math.nan] * 6, 1.0, 1.4), "moveJ: q is not finite"),
        (lambda c, q: c.moveJ(q, 0.0, 1.4), "moveJ: speed must be > 0"),
        (lambda c, q: c.moveJ(q, 1.0, 0.0), "moveJ: acceleration must be > 0"),
        (lambda c, q: c.moveL([math.nan, 0, 0.3, 0, math.pi, 0], 0.25, 1.2), "moveL: pose is not finite"),
        (lambda c, q: c.moveL_FK(q, 0.0, 1.2), "moveL_FK: speed must be > 0"),
    ],
    ids=["nan joints", "speed 0", "acceleration 0", "nan pose", "movel_fk speed 0"],
)
def test_bad_motion_commands_are_refused_and_the_client_gets_control_back(sim, clients, call, why):
    receive, control = clients
    q = _settled(receive)
    target = list(q)
    target[0] += 0.2
    t0 = time.monotonic()
    assert not call(control, target)
    assert time.monotonic() - t0 < HANG_S, "the refusal answers, never a hang"
    assert np.allclose(receive.getActualQ(), q, atol=1e-3) and np.all(np.isfinite(receive.getActualQ()))
    wait_for(lambda: why in sim.log_path.read_text(), LOADED_WAIT_S, f"the sim log to say {why!r}")
    _recover(control)
    assert control.moveJ(target, 1.0, 1.4) and control.moveJ(q, 1.0, 1.4)


def test_a_servo_stream_with_a_nan_target_stops_the_program_without_moving(sim, clients):
    receive, control = clients
    q = _settled(receive)
    control.servoJ([math.nan, *q[1:]], 0.0, 0.0, 0.008, 0.1, 300)
    wait_for(lambda: not control.isProgramRunning(), LOADED_WAIT_S, "the program to stop")
    assert np.allclose(receive.getActualQ(), q, atol=1e-3)
    assert "servoJ: q is not finite" in sim.log_path.read_text()
    # the servo command stays in the command register (real-time commands are not cleared): a restarted script
    # would run it again, on a real controller as here; any call clears it while the program is stopped
    assert not control.servoStop()
    _recover(control)
    assert control.moveJ(q, 1.0, 1.4)


def test_the_client_itself_refuses_speeds_out_of_its_range(clients):
    receive, control = clients
    with pytest.raises((ValueError, RuntimeError, OverflowError)):
        control.moveJ(receive.getActualQ(), -1.0, 1.4)
