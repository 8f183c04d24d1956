"""Every bench's verdict: named conditions against limits, a line that names what failed, exit 1 on NOT met,
limits a run may replace with `--goal KEY=VALUE`."""

from __future__ import annotations

import argparse
import math

import pytest

from services.runtime.goal_line import Goal, Limit, goal_argument, goal_of

LIMITS = (
    Limit("ratio", "typed / raw <= {limit}x", 1.5),
    Limit("rate_hz", "detection >= {limit} Hz", 30.0, at_most=False),
)


def test_met_only_when_every_condition_holds_and_the_line_says_which_failed() -> None:
    goal = Goal(LIMITS)
    assert goal.judge("ratio", 1.2, "1.20x")
    assert goal.judge("rate_hz", 41.0, "41 Hz")
    assert goal.met and goal.exit_code == 0
    assert goal.line(goal.text()) == "goal (typed / raw <= 1.5x; detection >= 30 Hz): met (1.20x, 41 Hz)"
    goal.require("a push after the fuzz ok", False, "push after: refused")
    assert not goal.met and goal.exit_code == 1
    line = goal.line("t")
    assert line.startswith("goal (t): NOT met: a push after the fuzz ok: push after: refused (ok: 1.20x, 41 Hz)")


def test_nothing_measured_nan_and_inf_fail() -> None:
    assert not Goal(LIMITS).met  # no condition judged: never met
    assert "NOT met: nothing was judged" in Goal(LIMITS).line("t")
    for figure in (None, math.nan, math.inf):
        goal = Goal(LIMITS)
        goal.judge("ratio", figure, "x")
        assert not goal.met, figure
    goal = Goal(LIMITS)
    goal.judge("rate_hz", None, "-")
    assert "(not measured)" in goal.line("t")


def test_a_met_verdict_names_no_failure_and_the_old_soft_check_is_gone() -> None:
    """The old bench test asserted `"met" in last_line`, which "NOT met" satisfies too."""
    goal = Goal(LIMITS)
    goal.judge("ratio", 2.0, "2.00x")
    line = goal.line("t")
    assert "met" in line and ": NOT met:" in line and not line.split(":")[1].strip().startswith("met")


def test_limits_are_replaced_from_the_command_line_and_bad_keys_refused() -> None:
    parser = argparse.ArgumentParser()
    goal_argument(parser, LIMITS)
    args = parser.parse_args(["--goal", "ratio=0.5"])
    goal = goal_of(args, LIMITS)
    assert goal.limit("ratio") == 0.5 and goal.limit("rate_hz") == 30.0
    assert not goal.judge("ratio", 1.2, "1.20x")
    assert goal.text().startswith("typed / raw <= 0.5x")
    for bad in ("speed=2", "ratio", "ratio=fast", "ratio=nan", "ratio=inf"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--goal", bad])
    with pytest.raises(ValueError, match="unknown goal key"):
        Goal(LIMITS, {"speed": 1.0})
