"""Yu 2016's repeat protocol as the fidelity bench states it: the push on the cell's box, the spread as a share of
the mean motion, the band around Table IV's row."""

from __future__ import annotations

import math

import pytest

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.sim.box_pushes import PushOutcome, SidePush
from services.sim.paper_repeats import PAPER_START, PaperSpread, paper_push, run_paper_repeats


def _outcome(forward_mm: float, rotation_deg: float) -> PushOutcome:
    return PushOutcome(forward_mm / 1000, 0.0, math.radians(rotation_deg), 0.0)


def test_the_paper_push_is_halfway_between_middle_and_end_along_the_normal_for_15_cm():
    push = paper_push(CellConfig())
    assert push.offset_m == pytest.approx(0.23 / 4) and push.angle_rad == 0.0 and push.distance_m == 0.15


def test_the_spread_is_a_share_of_the_mean_motion_and_judged_in_a_band_around_table_iv():
    # forward 100 +- 7.1 mm, rotation 30 +- 1.29 deg: the abs row's 7.1 % and 4.3 % exactly
    spread = PaperSpread("abs", [_outcome(92.9, 28.71), _outcome(107.1, 31.29)])
    assert spread.translation_std_percent() == pytest.approx(7.1)
    assert spread.rotation_std_percent() == pytest.approx(4.3)
    assert spread.ratios() == pytest.approx((1.0, 1.0))
    assert spread.within(1.5)
    quiet = PaperSpread("abs", [_outcome(99.0, 29.9), _outcome(101.0, 30.1)])  # 1 % and 0.3 %
    assert not quiet.within(1.5)
    assert PaperSpread("pu", spread.outcomes).ratios()[0] == pytest.approx(7.1 / 12.5)


def test_the_protocol_pushes_from_one_start_and_refuses_what_it_cannot_judge():
    seen: list[tuple[SidePush, SE2Pose]] = []

    def push(side: SidePush, start: SE2Pose) -> PushOutcome:
        seen.append((side, start))
        return _outcome(100.0 + len(seen), 30.0)

    ticks = []
    spread = run_paper_repeats(push, CellConfig(), "delrin", 3, lambda: ticks.append(1))
    assert len(spread.outcomes) == 3 and len(ticks) == 3 and spread.paper.rotation_std_percent == 1.6
    assert {start for _, start in seen} == {PAPER_START}
    with pytest.raises(ValueError, match="2 or more repeats"):
        run_paper_repeats(push, CellConfig(), "abs", 1, lambda: None)
    with pytest.raises(ValueError, match="'steel' is not one of"):
        run_paper_repeats(push, CellConfig(), "steel", 3, lambda: None)
