"""What a soak run measured, and whether it meets the goal: pure logic over samples (no I/O)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

from lab_config.cell import ZonesConfig
from protocols.messages import PushSample
from services.runtime.goal_line import Goal, Limit

RSS_GROWTH_GOAL = 0.10  # issue 14: RSS growth < 10 % after warm-up, every service
FD_SLACK_COUNT = 4  # "flat": at most this many more open descriptors than at the end of warm-up
SOAK_LIMITS = (
    Limit("rss_growth_ratio", "every service's RSS grows at most {limit} after warm-up", RSS_GROWTH_GOAL),
    Limit("fd_growth", "file descriptors +{limit} at most", FD_SLACK_COUNT),
    Limit("restarts", "at most {limit} restarts", 0),
)
WARMUP_FRACTION = 0.1  # the first 10 % of the pushes: imports, caches, the first MCAP chunks, allocator pools
SMOOTH_SAMPLES = 3  # RSS read as the median of this many consecutive samples (one sample may catch a burst)


@dataclass(frozen=True)
class ProcessReading:
    service: str
    pid: int
    rss_mb: float
    fds: int


@dataclass(frozen=True)
class SoakSample:
    elapsed_s: float
    pushes: int
    mcap_bytes: int
    processes: tuple[ProcessReading, ...]


@dataclass(frozen=True)
class ServiceFigures:
    service: str
    rss_start_mb: float  # at the end of warm-up
    rss_peak_mb: float  # after warm-up, smoothed
    rss_end_mb: float
    slope_mb_per_kpush: float  # least-squares after warm-up
    fds_start: int
    fds_max: int
    pids: int  # distinct pids seen: 1 unless it was restarted

    @property
    def growth(self) -> float:
        return self.rss_peak_mb / self.rss_start_mb - 1.0 if self.rss_start_mb > 0 else float("inf")

    @property
    def rss_ok(self) -> bool:
        return self.growth <= RSS_GROWTH_GOAL

    @property
    def fds_ok(self) -> bool:
        return self.fds_max - self.fds_start <= FD_SLACK_COUNT


@dataclass(frozen=True)
class ZoneFigures:
    """Zone excursions from the dataset: pushes that left the box in the emergency zone, and whether the
    explorer put it back before the next push; plus the ground truth's worst moment off the table."""

    excursions: int = 0
    unrecovered: int = 0  # next push made without an intervention from a box left in the emergency zone
    started_in_emergency: int = 0  # pushes whose measured start lies in the emergency zone
    true_off_table: int = 0  # ground-truth poses seen outside the table top
    interventions: int = 0

    @property
    def ok(self) -> bool:
        return self.unrecovered == 0 and self.started_in_emergency == 0 and self.true_off_table == 0


@dataclass
class SoakFigures:
    wanted: int
    samples: list[SoakSample]
    zones: ZoneFigures
    restarts: dict[str, int] = field(default_factory=dict)
    services: list[ServiceFigures] = field(default_factory=list)
    error: str = ""

    @property
    def pushes(self) -> int:
        return self.samples[-1].pushes if self.samples else 0

    @property
    def seconds(self) -> float:
        return self.samples[-1].elapsed_s if self.samples else 0.0

    @property
    def rate_per_h(self) -> float:
        return self.pushes * 3600 / self.seconds if self.seconds > 0 else 0.0

    @property
    def mcap_mb_per_kpush(self) -> float:
        return self.samples[-1].mcap_bytes / 1e6 / (self.pushes / 1000) if self.pushes else 0.0

    def judge(self, goal: Goal) -> None:
        """The conditions of SOAK_LIMITS and the zones, into `goal`."""
        if self.error:
            goal.require("the soak ran", False, self.error)
            return
        goal.require(
            f"{self.wanted} pushes made",
            self.pushes >= self.wanted,
            f"{self.pushes} pushes in {self.seconds / 3600:.2f} h ({self.rate_per_h:,.0f}/h)",
        )
        worst = max(self.services, key=lambda s: s.growth, default=None)
        goal.judge(
            "rss_growth_ratio",
            worst.growth if worst else None,
            f"largest RSS growth {worst.service} {worst.growth:+.1%}" if worst else "no service sampled",
        )
        fds = max((s.fds_max - s.fds_start for s in self.services), default=None)
        goal.judge("fd_growth", fds, f"descriptors +{fds} at most" if fds is not None else "no service sampled")
        restarts = sum(self.restarts.values()) + sum(s.pids - 1 for s in self.services)
        goal.judge("restarts", restarts, f"restarts {restarts}")
        z = self.zones
        goal.require(
            ZONE_CONDITION,
            z.ok,
            f"{z.excursions} excursion(s) into the emergency zone, {z.unrecovered} not put back, "
            f"{z.started_in_emergency} push(es) started there, {z.true_off_table} true pose(s) off the table",
        )


ZONE_CONDITION = "the box never beyond the emergency zone without being put back"


def _smoothed(values: list[float]) -> list[float]:
    if len(values) < SMOOTH_SAMPLES:
        return values
    return [statistics.median(values[i : i + SMOOTH_SAMPLES]) for i in range(len(values) - SMOOTH_SAMPLES + 1)]


def _slope(xs: list[float], ys: list[float]) -> float:
    if len(xs) < 2 or max(xs) == min(xs):
        return 0.0
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum((x - mx) ** 2 for x in xs)


def service_figures(samples: list[SoakSample], wanted: int) -> list[ServiceFigures]:
    """Per service: RSS and descriptors at the end of warm-up against everything after it."""
    warm = [s for s in samples if s.pushes >= WARMUP_FRACTION * wanted] or samples[-1:]
    names = sorted({p.service for s in samples for p in s.processes})
    out = []
    for name in names:
        rows = [(s.pushes, p) for s in warm for p in s.processes if p.service == name]
        every = [p for s in samples for p in s.processes if p.service == name]
        if not rows:
            continue
        rss = _smoothed([p.rss_mb for _, p in rows])
        out.append(
            ServiceFigures(
                service=name,
                rss_start_mb=rss[0],
                rss_peak_mb=max(rss),
                rss_end_mb=rss[-1],
                slope_mb_per_kpush=1000 * _slope([float(n) for n, _ in rows], [p.rss_mb for _, p in rows]),
                fds_start=rows[0][1].fds,
                fds_max=max(p.fds for _, p in rows),
                pids=len({p.pid for p in every}),
            )
        )
    return out


def zone_figures(samples: list[PushSample], zones: ZonesConfig, true_off_table: int) -> ZoneFigures:
    """Walk the pushes in order: one ending in the emergency zone must be followed by an intervention."""
    ordered = sorted(samples, key=lambda s: s.sample_id)
    excursions = unrecovered = started = 0
    for i, sample in enumerate(ordered):
        if zones.zone_of(sample.start_pose.x_m, sample.start_pose.y_m) == "emergency":
            started += 1
        if zones.zone_of(sample.result_pose.x_m, sample.result_pose.y_m) != "emergency":
            continue
        excursions += 1
        if i + 1 < len(ordered) and ordered[i + 1].interventions_count == 0:
            unrecovered += 1
    return ZoneFigures(
        excursions=excursions,
        unrecovered=unrecovered,
        started_in_emergency=started,
        true_off_table=true_off_table,
        interventions=sum(s.interventions_count for s in ordered),
    )


def goal_line(figures: SoakFigures, goal: Goal) -> str:
    """Judge the soak into `goal` and say it in one line."""
    figures.judge(goal)
    return goal.line(f"{figures.wanted} pushes; {goal.text()}; {ZONE_CONDITION}")
