import math

import numpy as np
import pytest

from services.sim import ur_kinematics as kin


def test_forward_kinematics_matches_universal_robots_reference():
    # rtde-server-facts.md: q = [0, -pi/2, 0, -pi/2, 0, 0] -> flange (0, -0.19145, 1.00106), rv (0, -2.2214, 2.2214)
    t = kin.forward(kin.UR5, [0, -math.pi / 2, 0, -math.pi / 2, 0, 0])
    assert t[:3, 3] == pytest.approx([0, -0.19145, 1.00106], abs=1e-4)
    # a rotation by pi: rv and -rv are the same rotation, and which one comes out is a tie; compare rotations
    assert t[:3, :3] == pytest.approx(kin.rotvec_to_matrix((0, -2.2214, 2.2214)), abs=1e-4)


@pytest.mark.parametrize("dh", [kin.UR5, kin.UR5E], ids=["ur5", "ur5e"])
def test_analytic_ik_round_trips_on_random_poses(dh):
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = rng.uniform(-math.pi, math.pi, 6)
        target = kin.forward(dh, q)
        solutions = kin.inverse_all(dh, target)
        assert 1 <= len(solutions) <= 8
        assert all(np.allclose(kin.forward(dh, s), target, atol=1e-6) for s in solutions)
        assert np.allclose(kin.inverse_near(dh, target, q), q, atol=1e-6)
        assert np.allclose(kin.inverse_tracking(dh, target, q), q, atol=1e-6)


def test_ik_with_a_tool_and_out_of_reach():
    tcp = (0.0, 0.0, 0.142, 0.0, 0.0, 0.0)
    q = np.array([1.57, -1.9, 1.9, -1.57, -1.57, 0.0])
    target = kin.forward(kin.UR5, q, tcp)
    assert np.allclose(kin.inverse_near(kin.UR5, target, q, tcp), q, atol=1e-6)
    assert kin.inverse_near(kin.UR5, kin.pose_to_matrix([1.5, 0, 0.2, 0, math.pi, 0]), q) is None


def test_rotation_vectors_round_trip_including_near_pi():
    rng = np.random.default_rng(1)
    for angle in (0.0, 1e-8, 0.5, 3.0, math.pi - 1e-7):
        axis = rng.normal(size=3)
        rv = axis / np.linalg.norm(axis) * angle
        back = kin.matrix_to_rotvec(kin.rotvec_to_matrix(rv))
        assert np.allclose(kin.rotvec_to_matrix(back), kin.rotvec_to_matrix(rv), atol=1e-6)


def test_nearest_equivalent_respects_limits():
    q = kin.nearest_equivalent(np.array([3.0, 0, 0, 0, 0, -3.0]), np.array([-3.2, 0, 0, 0, 0, 9.0]))
    assert q[0] == pytest.approx(3.0 - 2 * math.pi)
    assert abs(q[5]) <= 2 * math.pi


@pytest.mark.parametrize("dh", [kin.UR5, kin.UR5E])
def test_closed_form_forward_equals_the_dh_chain(dh):
    rng = np.random.default_rng(5)
    tcp = (0.01, -0.02, 0.2, 0.1, -0.2, 0.3)
    for _ in range(500):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        assert np.abs(kin.forward(dh, q) - kin.forward_chain(dh, q)).max() < 1e-12
        assert np.abs(kin.forward(dh, q, tcp) - kin.forward_chain(dh, q, tcp)).max() < 1e-12


@pytest.mark.parametrize("dh", [kin.UR5, kin.UR5E], ids=["ur5", "ur5e"])
def test_tracking_ik_follows_the_branch_of_a_nearby_seed(dh):
    """A motion's next step: the scalar closed form picks the same solution as the search over all eight (away
    from the elbow and wrist singularities, where two branches are equally near the seed)."""
    rng = np.random.default_rng(7)
    tcp = (0.0, 0.0, 0.18, 0.0, 0.0, 0.0)
    checked = 0
    while checked < 300:
        q = rng.uniform(-math.pi, math.pi, 6)
        if min(abs(math.sin(q[2])), abs(math.sin(q[4]))) < 0.2:
            continue
        seed = q + rng.normal(scale=0.01, size=6)
        target = kin.forward(dh, q, tcp)
        tracked = kin.inverse_tracking(dh, target, seed, tcp)
        assert tracked is not None
        assert np.abs(kin.forward(dh, tracked, tcp) - target).max() < 1e-6
        assert np.allclose(tracked, kin.inverse_near(dh, target, seed, tcp), atol=1e-6)
        checked += 1


def test_tracking_ik_refuses_nan_and_unreachable_targets():
    q = np.array([1.57, -1.9, 1.9, -1.57, -1.57, 0.0])
    bad = kin.forward(kin.UR5, q)
    bad[0, 3] = math.nan
    assert kin.inverse_tracking(kin.UR5, bad, q) is None
    assert kin.inverse_tracking(kin.UR5, kin.pose_to_matrix([1.5, 0, 0.2, 0, math.pi, 0]), q) is None
