"""The plan bench's verdict over its runs: success by the sim's true pose (the camera's verdict only beside it),
collisions of any part and kind, time per plan; obstacle scenarios are those with obstacles, whatever their kind."""

from __future__ import annotations

from services.runtime.goal_line import Goal
from services.tools.plan_bench.commands import PLAN_LIMITS
from services.tools.plan_bench.plan_bench import BenchRun, RunResult, judge, row_of


def _result(scenario: str, true_error: float, camera: bool, collisions: dict[str, int] | None = None,
            plan_times: tuple[float, ...] = (0.2,), obstacles: bool = True) -> RunResult:  # fmt: skip
    kinds = collisions or {}
    return RunResult(
        run=BenchRun(scenario, "chained", "multi_step", 0), kind="u_turn", with_obstacles=obstacles,
        reached=true_error <= 0.05, camera_reached=camera, pushes=10, true_error=true_error,
        measured_error=0.04, collisions=sum(kinds.values()), collisions_by_kind=kinds,
        solve_times_s=list(plan_times), plan_times_s=list(plan_times), plans=1, reused_plans=0, failed_solves=0,
        reason="", wall_s=1.0,
    )  # fmt: skip


def test_success_is_the_true_poses_and_the_cameras_is_reported_beside_it() -> None:
    results = [_result(f"s{i}", 0.03, True) for i in range(37)] + [_result("edge", 0.054, True) for _ in range(3)]
    row = row_of("all", results)
    assert row.success == 37 / 40 and row.camera_success == 1.0
    goal = Goal(PLAN_LIMITS)
    detail = judge(results, goal)
    assert not goal.met and "37/40 = 92.5 % by the true pose" in goal.line("t", detail)
    assert "the camera's verdict: 40/40 reached" in detail


def test_any_part_colliding_fails_the_goal_and_the_kinds_are_named() -> None:
    results = [_result("a", 0.02, True), _result("b", 0.02, True, {"pusher-obstacle": 1, "box-table edge": 2})]
    goal = Goal(PLAN_LIMITS)
    judge(results, goal)
    assert "3 collision(s) (box-table edge 2, pusher-obstacle 1)" in goal.line("t")
    assert not goal.met


def test_the_time_goal_is_per_plan_and_scenarios_without_obstacles_do_not_count() -> None:
    """A plan that took two solves of about 3 s is a 5.9 s plan: under 5 s per solve, over it per plan."""
    slow = _result("a", 0.02, True, plan_times=(3.0, 2.9))
    slow.plan_times_s = [5.9]
    free = _result("free", 0.2, False, obstacles=False)  # no obstacles: not in the goal, though it failed
    runs = [slow, *[_result(f"s{i}", 0.02, True) for i in range(3)], free]
    assert row_of("solves", runs[:4]).solve_p95_s < 5.0
    goal = Goal(PLAN_LIMITS)
    detail = judge(runs, goal)
    line = goal.line("t", detail)
    assert "4/4 = 100.0 %" in line and "NOT met: p95 <= 5 s" in line and "p95 5.04 s over 4 plans" in line
    assert "per OMPL solve: median 0.20 s, p95 2.98 s over 5 solves" in line  # every solve under 5 s
