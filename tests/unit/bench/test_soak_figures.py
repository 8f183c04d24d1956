"""The soak's verdict from its samples: RSS growth after warm-up, flat descriptors, restarts, zone excursions."""

from __future__ import annotations

from lab_config.cell import ZonesConfig
from protocols.message_examples import EXAMPLES
from protocols.messages import PushSample, SE2Pose
from services.runtime.goal_line import Goal
from services.tools.bench.soak_figures import (
    SOAK_LIMITS,
    ProcessReading,
    SoakFigures,
    SoakSample,
    ZoneFigures,
    goal_line,
    service_figures,
    zone_figures,
)


def _samples(rss: list[float], fds: list[int], pushes_each: int = 100) -> list[SoakSample]:
    return [
        SoakSample(i * 5.0, i * pushes_each, i * 1000, (ProcessReading("sim", 42, mb, fd),))
        for i, (mb, fd) in enumerate(zip(rss, fds, strict=True))
    ]


def test_warm_up_growth_is_forgiven_and_later_growth_is_not() -> None:
    # 10 samples of 100 pushes: warm-up ends at push 100 (10 % of 1000)
    flat = service_figures(_samples([50, 290, 300, 301, 300, 302, 301, 303, 302, 304], [40] * 10), 900)
    assert flat[0].rss_ok and flat[0].fds_ok and flat[0].growth < 0.02
    leaking = service_figures(_samples([290, 300, 310, 320, 330, 340, 350, 360, 370, 380], [40] * 10), 900)
    assert not leaking[0].rss_ok and leaking[0].slope_mb_per_kpush > 50
    fd_leak = service_figures(_samples([300] * 10, [40, 40, 41, 42, 43, 44, 45, 46, 47, 48]), 900)
    assert not fd_leak[0].fds_ok


def test_an_excursion_must_be_followed_by_an_intervention() -> None:
    zones = ZonesConfig()
    base = EXAMPLES[PushSample]
    inside, outside = SE2Pose.of(0.0, 0.0, 0.0), SE2Pose.of(0.3, 0.0, 0.0)

    def sample(i: int, start: SE2Pose, result: SE2Pose, interventions: int = 0) -> PushSample:
        return base.model_copy(
            update={
                "sample_id": f"r0-{i:06d}",
                "start_pose": start,
                "result_pose": result,
                "interventions_count": interventions,
            }
        )

    put_back = [sample(0, inside, outside), sample(1, inside, inside, interventions=1)]
    assert zone_figures(put_back, zones, 0) == ZoneFigures(excursions=1, interventions=1)
    pushed_on = [sample(0, inside, outside), sample(1, outside, inside)]
    z = zone_figures(pushed_on, zones, 0)
    assert (z.unrecovered, z.started_in_emergency, z.ok) == (1, 1, False)


def test_the_goal_line_says_met_only_when_everything_holds() -> None:
    samples = _samples([300] * 12, [40] * 12)
    good = SoakFigures(1000, samples, ZoneFigures(), {}, service_figures(samples, 1000))
    line = goal_line(good, goal := Goal(SOAK_LIMITS))
    assert good.pushes == 1100 and goal.met and goal.exit_code == 0
    assert line.startswith("goal (1000 pushes;") and ": met (1100 pushes" in line
    restarted = SoakFigures(1000, samples, ZoneFigures(), {"sim": 1}, service_figures(samples, 1000))
    assert ": NOT met: at most 0 restarts: restarts 1" in goal_line(restarted, Goal(SOAK_LIMITS))
    short = SoakFigures(5000, samples, ZoneFigures(), {}, service_figures(samples, 5000))
    assert ": NOT met: 5000 pushes made: 1100 pushes" in goal_line(short, goal := Goal(SOAK_LIMITS))
    assert goal.exit_code == 1
    failed = SoakFigures(1000, samples, ZoneFigures(), {}, [], error="the lab did not start")
    assert ": NOT met: the soak ran: the lab did not start" in goal_line(failed, Goal(SOAK_LIMITS))
    stricter = Goal(SOAK_LIMITS, {"rss_growth_ratio": -1.0})  # growth below zero: cannot hold
    assert ": NOT met: every service's RSS grows at most -1 after warm-up" in goal_line(good, stricter)
