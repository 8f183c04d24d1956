"""The analytic quasi-static model (protocols/limit_surface.py): the mechanics it must get right."""

import math

import numpy as np
import pytest

from protocols.limit_surface import contact_velocity, predict_transforms, pushed_twist, sticking_twist

L, W = 0.23, 0.162


def push(x_a: float, y_a: float, alpha: float, beta: float, d: float) -> np.ndarray:
    return np.array([[x_a, y_a, alpha, beta, d]])


def test_a_central_push_along_the_normal_translates_by_its_distance() -> None:
    for mu in (0.0, 0.3, 1.0):
        t = predict_transforms(push(0.0, -W / 2, math.pi / 2, 0.0, 0.03), L, W, 0.1, mu)[0]
        assert t == pytest.approx([0.0, 0.03, 0.0], abs=1e-9)


def test_an_off_centre_push_turns_the_box_away_from_the_pusher() -> None:
    left = predict_transforms(push(0.08, -W / 2, math.pi / 2, 0.0, 0.03), L, W, 0.1, 0.5)[0]
    right = predict_transforms(push(-0.08, -W / 2, math.pi / 2, 0.0, 0.03), L, W, 0.1, 0.5)[0]
    assert left[2] > 0.05 and right[2] == pytest.approx(-left[2])  # mirror images
    assert 0 < left[1] < 0.03  # part of the push goes into the turn


def test_a_sticking_contact_moves_with_the_pusher() -> None:
    rng = np.random.default_rng(0)
    contact = rng.uniform(-0.1, 0.1, (50, 2))
    v = rng.normal(size=(50, 2))
    twist = sticking_twist(contact, v, 0.09)
    assert contact_velocity(twist, contact) == pytest.approx(v, abs=1e-12)


def test_a_frictionless_pusher_pushes_only_along_the_normal() -> None:
    contact = np.array([[0.05, -W / 2]])
    normal = np.array([[0.0, 1.0]])
    slanted = np.array([[math.sin(0.4), math.cos(0.4)]])
    twist = pushed_twist(contact, normal, slanted, 0.1, 0.0)
    # the force is along the normal: the twist is (0, f, x f / c^2)
    assert twist[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert twist[0, 2] == pytest.approx(twist[0, 1] * 0.05 / 0.1**2)
    # and the contact's normal velocity is the pusher's
    assert contact_velocity(twist, contact)[0, 1] == pytest.approx(slanted[0, 1])
    assert np.all(pushed_twist(contact, normal, -slanted, 0.1, 0.5) == 0)  # pulling away moves nothing


def _bottom_pushes(rng: np.random.Generator, n: int) -> np.ndarray:
    """n pushes from the -y face, approach and angle and distance drawn."""
    return np.column_stack(
        [rng.uniform(-0.1, 0.1, n), np.full(n, -W / 2), np.full(n, math.pi / 2), rng.uniform(-0.5, 0.5, n),
         rng.uniform(0.005, 0.03, n)]
    )  # fmt: skip


def test_a_batch_equals_its_rows_and_bad_input_is_refused() -> None:
    rows = _bottom_pushes(np.random.default_rng(2), 6)
    batch = predict_transforms(rows, L, W, 0.1, 0.4)
    for i in range(6):
        assert predict_transforms(rows[i : i + 1], L, W, 0.1, 0.4)[0] == pytest.approx(batch[i])
    rows[2, 4] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        predict_transforms(rows, L, W, 0.1, 0.4)
    with pytest.raises(ValueError, match="out of range"):
        predict_transforms(rows[:1], L, W, -0.1, 0.4)
    with pytest.raises(ValueError, match=r"\(n, 5\)"):
        predict_transforms(rows[:, :4], L, W, 0.1, 0.4)


def test_parameters_per_push_equal_one_call_per_push_and_bad_ones_are_refused() -> None:
    """What the analytic fit's grid uses: the pushes repeated, each with its own c and mu."""
    rng = np.random.default_rng(3)
    rows = _bottom_pushes(rng, 5)
    c, mu = rng.uniform(0.03, 0.13, 5), rng.uniform(0.0, 1.2, 5)
    batch = predict_transforms(rows, L, W, c, mu)
    for i in range(5):
        assert np.array_equal(predict_transforms(rows[i : i + 1], L, W, float(c[i]), float(mu[i]))[0], batch[i])
    with pytest.raises(ValueError, match=r"one value or one per push \(5\)"):
        predict_transforms(rows, L, W, c[:3], 0.4)
    for bad_c, bad_mu in ((np.where(np.arange(5) == 2, np.nan, c), mu), (c, np.where(np.arange(5) == 1, -0.1, mu))):
        with pytest.raises(ValueError, match="out of range"):
            predict_transforms(rows, L, W, bad_c, bad_mu)
