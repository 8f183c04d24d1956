"""bench sim's two sides: the in-process cycle ends its moves as a moveL through ur_rtde does (no settle padding
its baseline), and the modes are interleaved so a slow stretch of the machine falls on both."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest

from services.sim import rtde_bench
from services.sim.scripted_push import InProcessArm


def test_the_in_process_cycle_adds_no_settle_after_its_moves(monkeypatch: pytest.MonkeyPatch) -> None:
    settles: list[float] = []
    move_l = InProcessArm.move_l

    def recording_move_l(self: InProcessArm, point, speed, accel, settle_s: float = 0.2) -> None:  # type: ignore[no-untyped-def]
        settles.append(settle_s)
        move_l(self, point, speed, accel, settle_s=settle_s)

    monkeypatch.setattr(InProcessArm, "move_l", recording_move_l)
    with rtde_bench.in_process_cycle() as one:
        seconds = one()
    assert seconds > 0
    assert settles == [0.0] * 5  # above, down, to contact, through, retreat: each ends with its trajectory


def test_the_modes_alternate_abba_after_one_uncounted_warm_up_of_each(monkeypatch: pytest.MonkeyPatch) -> None:
    order: list[str] = []

    def mode(name: str, seconds: float) -> Callable[[], Iterator[Callable[[], float]]]:
        @contextmanager
        def cycle() -> Iterator[Callable[[], float]]:
            def one() -> float:
                order.append(name)
                return seconds

            yield one

        return cycle

    monkeypatch.setattr(rtde_bench, "in_process_cycle", mode("A", 1.0))
    monkeypatch.setattr(rtde_bench, "rtde_cycle", mode("B", 1.5))
    comparison = rtde_bench.interleaved_cycles(3)
    assert "".join(order) == "AB" + "AB" + "BA" + "AB"
    assert comparison.local.seconds == [1.0] * 3 and comparison.remote.seconds == [1.5] * 3  # warm-ups not counted
    assert comparison.ratio == pytest.approx(1.5) and comparison.pair_ratios() == pytest.approx([1.5] * 3)
