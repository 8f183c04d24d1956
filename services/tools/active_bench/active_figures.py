"""What `pushlab bench active` concludes from its runs (pure): each strategy's learning curve (the announced
version's error on the held-out set at each checkpoint, mean and spread over seeds), the pushes each needs to reach
random exploration's final error, and the goal line's conditions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from services.runtime.goal_line import Goal, Limit

if TYPE_CHECKING:  # the CLI parser imports the limits: no dataset or learner modules for that
    from services.tools.active_bench.active_run import RunResult

EXPLORATION_LIMITS = (
    Limit("reach_share", "uncertainty reaches random's final test error by {limit} of the pushes (mean of seeds)", 0.6),
    Limit("final_ratio", "its final test error <= {limit}x random's", 1.0),
    Limit("online_offline_ratio", "each announced version within {limit}x of one trained offline on its pushes", 1.1),
    Limit("seeds", "at least {limit} seeds a strategy", 3, at_most=False),
)
PLANNING_LIMITS = (
    Limit("spread_contacts", "spread-aware planning: at most {limit} box-obstacle contacts", 0),
    Limit("success_drop", "its success at most {limit} below the fixed clearance's", 0.0),
)
#: both parts (`--no-planning`: the exploration part's alone)
ACTIVE_LIMITS = EXPLORATION_LIMITS + PLANNING_LIMITS


@dataclass(frozen=True)
class Curve:
    strategy: str
    pushes: tuple[int, ...]  # checkpoints every seed of it reached
    mean_m: tuple[float, ...]
    std_m: tuple[float, ...]
    seeds: int

    @property
    def final_m(self) -> float:
        return self.mean_m[-1] if self.mean_m else float("nan")

    def pushes_to_reach(self, error_m: float) -> int | None:
        """The first checkpoint whose mean error is at or below `error_m`; None: never."""
        return next((n for n, e in zip(self.pushes, self.mean_m, strict=True) if e <= error_m), None)


def curve_of(strategy: str, runs: Sequence[RunResult]) -> Curve:
    mine = [r for r in runs if r.strategy == strategy and r.points]
    if not mine:
        return Curve(strategy, (), (), (), 0)
    common = sorted(set.intersection(*({p.pushes for p in r.points} for r in mine)))
    errors = np.array([[next(p.announced_test_m for p in r.points if p.pushes == n) for n in common] for r in mine])
    return Curve(strategy, tuple(common), tuple(errors.mean(axis=0)), tuple(errors.std(axis=0)), len(mine))


def online_offline_ratios(runs: Sequence[RunResult]) -> list[float]:
    """Each announced version's held-out error over the offline model's on the same pushes."""
    return [
        p.online_test_m / p.offline_test_m
        for r in runs
        for p in r.points
        if p.online_test_m is not None and p.offline_test_m
    ]


def judge(runs: Sequence[RunResult], budget: int, goal: Goal, offline_check: bool = True) -> str:
    """Hold the runs against ACTIVE_LIMITS; the detail the goal line adds."""
    random, active = curve_of("random", runs), curve_of("uncertainty", runs)
    goal.judge("seeds", min(random.seeds, active.seeds), f"{min(random.seeds, active.seeds)} seeds")
    if not random.pushes or not active.pushes:
        goal.require("both strategies measured", False, "random or uncertainty has no curve")
        return ""
    target = random.final_m
    reached = active.pushes_to_reach(target)
    share = reached / budget if reached is not None else None
    goal.judge("reach_share", share, f"uncertainty reached {target * 1000:.2f} mm at "
               f"{reached if reached is not None else 'no checkpoint'} of {budget} pushes")  # fmt: skip
    ratio = active.final_m / target
    goal.judge("final_ratio", ratio, f"final {active.final_m * 1000:.2f} mm, {ratio:.3f}x random's")
    if offline_check:
        ratios = online_offline_ratios(runs)
        worst = max(ratios) if ratios else None
        goal.judge("online_offline_ratio", worst,
                   f"worst of {len(ratios)} versions {worst:.3f}x" if worst is not None else "no version")  # fmt: skip
    return f"random {random.final_m * 1000:.2f} mm at {random.pushes[-1]} pushes ({random.seeds} seeds)"
