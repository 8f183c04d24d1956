"""The e-Series option: a UR5e reporting a 5.x controller, which ur_rtde drives at 500 Hz (and asks the dashboard
for its serial number and remote-control state, as it does for a real e-Series on a non-local address)."""

from __future__ import annotations

import itertools
import math

import pytest
import rtde_control
import rtde_receive

from services.sim import ur_kinematics as kin
from tests.helpers import wait_for
from tests.sim_process import running_sim

ADDRESS = "127.0.0.24"


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with running_sim(
        tmp_path_factory.mktemp("ur5e"),
        ADDRESS,
        real_time_factor=1.0,
        cell='[cell.robot]\nmodel = "ur5e"\n',
        controller_version="5.11.1.108318",
    ) as process:
        yield process


def test_ur5e_streams_at_500_hz_and_moves(sim):
    receive = rtde_receive.RTDEReceiveInterface(ADDRESS)
    control = rtde_control.RTDEControlInterface(ADDRESS)
    try:
        stamps = [receive.getTimestamp()]
        for _ in range(50):
            last = stamps[-1]
            stamps.append(
                wait_for(
                    lambda last=last: (t := receive.getTimestamp()) != last and t,
                    1,
                    "the next data package",
                    period_s=0.0005,
                )
            )
        steps = [b - a for a, b in itertools.pairwise(stamps)]
        assert min(steps) == pytest.approx(0.002, abs=1e-6), "one package per 2 ms control cycle"
        q = [0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0]
        assert control.getForwardKinematics(q, [0.0] * 6) == pytest.approx(
            list(kin.matrix_to_pose(kin.forward(kin.UR5E, q))), abs=1e-9
        )
        target = receive.getActualQ()
        target[0] += 0.2
        assert control.moveJ(target, 1.0, 1.4)
        wait_for(
            lambda: max(abs(a - b) for a, b in zip(receive.getActualQ(), target, strict=True)) < 0.001,
            2,
            "the UR5e at its target",
        )
    finally:
        control.stopScript()
        control.disconnect()
        receive.disconnect()
