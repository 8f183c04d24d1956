"""What `pushlab bench active` concludes (pure): the checkpoints, each strategy's mean curve over the seeds and
the pushes it needs to reach random's final error, the online-vs-offline ratios, the goal's conditions for both
parts (a strategy short of seeds, never reaching the target, or a planning comparison whose fixed side touched
nothing fails), the results file round trip, and the version the planning part takes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.runtime.goal_line import Goal
from services.tools.active_bench.active_bench import checkpoints, read_results, write_results
from services.tools.active_bench.active_figures import ACTIVE_LIMITS, curve_of, judge, online_offline_ratios
from services.tools.active_bench.active_run import RunResult, VersionPoint
from services.tools.active_bench.planning_part import PlanningSide, judge_planning


def _run(strategy: str, seed: int, errors_mm: list[float], offline_mm: list[float] | None = None) -> RunResult:
    pushes = [100 * (i + 1) for i in range(len(errors_mm))]
    offline = offline_mm or [None] * len(errors_mm)  # type: ignore[list-item]
    points = [
        VersionPoint(n, True, "better", e / 1000, e / 1000, o / 1000 if o else None, 0.01, 1.0)
        for n, e, o in zip(pushes, errors_mm, offline, strict=True)
    ]
    return RunResult(strategy, seed, points, pushes=pushes[-1])


def test_checkpoints_start_at_first_step_by_every_and_end_at_the_budget():
    assert checkpoints(1000, 50, 100) == (50, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000)
    assert checkpoints(60, 30, 25) == (30, 50, 60)
    for bad in ((10, 20, 5), (10, 0, 5), (10, 5, 0)):
        with pytest.raises(ValueError):
            checkpoints(*bad)


def test_the_curve_is_the_mean_over_seeds_and_reaching_is_the_first_checkpoint_at_or_below():
    runs = [_run("random", 1, [20, 12, 10]), _run("random", 2, [22, 14, 12]), _run("uncertainty", 1, [15, 10, 9])]
    c = curve_of("random", runs)
    assert c.pushes == (100, 200, 300) and c.seeds == 2
    assert np.allclose(c.mean_m, (0.021, 0.013, 0.011)) and np.allclose(c.std_m, (0.001, 0.001, 0.001))
    assert c.final_m == pytest.approx(0.011)
    assert curve_of("uncertainty", runs).pushes_to_reach(c.final_m) == 200
    assert c.pushes_to_reach(0.001) is None
    assert curve_of("coverage", runs).seeds == 0


def test_the_goal_is_met_only_with_enough_seeds_an_early_reach_and_an_offline_twin_close_by():
    good = [_run("random", s, [20, 15, 12, 11, 10], [20, 15, 12, 11, 10]) for s in (1, 2, 3)]
    good += [_run("uncertainty", s, [16, 10, 9.5, 9.4, 9.3], [16, 10, 9.5, 9.4, 9.0]) for s in (1, 2, 3)]
    goal = Goal(ACTIVE_LIMITS)
    detail = judge(good, 500, goal)
    assert goal.met, goal.line("t", detail)
    assert "reached 10.00 mm at 200 of 500 pushes" in goal.line("t", detail)
    assert max(online_offline_ratios(good)) == pytest.approx(9.3 / 9.0)

    short = Goal(ACTIVE_LIMITS)
    judge(good[:1] + good[3:4], 500, short)
    assert not short.met and "at least 3 seeds" in short.line("t")

    late = [_run("random", s, [20, 15, 12, 11, 10]) for s in (1, 2, 3)]
    late += [_run("uncertainty", s, [20, 15, 12, 11, 9.9]) for s in (1, 2, 3)]
    slow = Goal(ACTIVE_LIMITS)
    judge(late, 500, slow, offline_check=False)
    line = slow.line("t")
    assert "NOT met" in line and "uncertainty reached 10.00 mm at 500 of 500" in line

    missing = Goal(ACTIVE_LIMITS)
    judge(good[:3], 500, missing)
    assert not missing.met and "random or uncertainty has no curve" in missing.line("t")


def test_results_round_trip_through_the_results_file(tmp_path: Path):
    runs = [_run("random", 1, [20, 10], [19, 11]), _run("uncertainty", 1, [18, 9])]
    write_results(tmp_path, runs, {"pushes": 200, "strategies": ["random", "uncertainty"]})
    meta, back = read_results(tmp_path / "active.json")
    assert meta["pushes"] == 200 and back == runs


def _side(name: str, reached: list[bool], box_contacts: list[int], fallback: list[int] | None = None):  # type: ignore[no-untyped-def]
    from services.tools.plan_bench.plan_bench import BenchRun
    from services.tools.plan_bench.plan_bench import RunResult as PlanRun

    runs = []
    for i, (r, c) in enumerate(zip(reached, box_contacts, strict=True)):
        kinds = {"box-obstacle": c} if c else {}
        run = BenchRun("s", "chained", "multi_step", i)
        why = "" if r else "no plan found from the pose now"
        runs.append(PlanRun(run, "obstacle", True, r, r, 5, 0.01 if r else 0.2, 0.01, c, kinds, [], [], 1, 0, 0, why,
                            1.0, fallback_plans=(fallback or [0] * len(reached))[i]))  # fmt: skip
    return PlanningSide(name, runs)


def test_the_planning_table_counts_fallback_plans_and_the_misses_say_which_run_and_why():
    from rich.console import Console

    from services.tools.active_bench.active_report import planning_misses, planning_table

    fixed = _side("fixed", [True, True, False], [1, 0, 0])
    aware = _side("spread-aware", [True, False, True], [0, 0, 0], fallback=[2, 1, 0])
    console = Console(width=200, record=True)
    console.print(planning_table((fixed, aware)))
    table = console.export_text()
    assert "3 in 2 runs" in table and "0 in 0 runs" in table
    assert planning_misses((fixed, aware)) == [
        "fixed s seed 0: reached, 5 pushes, true error 10 mm, 1 box-obstacle contacts, 0 fallback plans",
        "fixed s seed 2: not reached (no plan found from the pose now), 5 pushes, true error 200 mm, 0 box-obstacle "
        "contacts, 0 fallback plans",
        "spread-aware s seed 1: not reached (no plan found from the pose now), 5 pushes, true error 200 mm, 0 "
        "box-obstacle contacts, 1 fallback plans",
    ]


def test_the_planning_part_needs_contacts_on_the_fixed_side_none_on_the_spread_side_and_no_less_success():
    fixed = _side("fixed", [True, True, False], [1, 0, 2])
    aware = _side("spread-aware", [True, True, True], [0, 0, 0])
    goal = Goal(ACTIVE_LIMITS)
    judge_planning(fixed, aware, 0.0, goal)
    assert goal.met, goal.line("t")
    nothing = Goal(ACTIVE_LIMITS)
    judge_planning(_side("fixed", [True], [0]), _side("spread-aware", [True], [0]), 0.0, nothing)
    assert "the fixed clearance touches obstacles" in nothing.line("t") and not nothing.met
    worse = Goal(ACTIVE_LIMITS)
    judge_planning(fixed, _side("spread-aware", [True, False, False], [0, 1, 0]), 0.0, worse)
    line = worse.line("t")
    assert "spread-aware: 1 box-obstacle contacts" in line and "success 1/3 vs fixed 2/3" in line


def test_a_stopped_bench_is_resumed_only_with_resume_and_only_with_the_same_budget(tmp_path: Path):
    from services.tools.active_bench.active_bench import _finished_runs

    meta = {"pushes": 200, "test_pushes": 10, "checkpoints": [100, 200]}
    assert _finished_runs(tmp_path, meta, resume=False) == []  # a new folder
    (tmp_path / "held-out").mkdir()
    with pytest.raises(FileExistsError, match="--resume"):
        _finished_runs(tmp_path, meta, resume=False)
    assert _finished_runs(tmp_path, meta, resume=True) == []  # stopped before any run finished
    runs = [_run("random", 1, [20, 10])]
    write_results(tmp_path, runs, meta)
    assert _finished_runs(tmp_path, meta, resume=True) == runs
    with pytest.raises(FileExistsError, match="checkpoints"):
        _finished_runs(tmp_path, {**meta, "checkpoints": [50, 200]}, resume=True)
