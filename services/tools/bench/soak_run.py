"""`pushlab bench soak`: the launcher runs the soak's lab on this process's main thread; a driver (a bus client)
samples every service's resident memory and open file descriptors from /proc, the session log's size, the
dataset's push count, the launcher's restart counts and the sim's ground truth, until the explorer has made the
pushes asked for."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

from lab_config import LabConfig
from protocols import push_dataset, topics
from protocols.bus import Bus, BusError
from protocols.messages import HubStatus, ObjectPose
from services.runtime.bounded_wait import wait_until
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.lab_watch import ServiceStatusWatch
from services.tools.bench.soak_figures import ProcessReading, SoakFigures, SoakSample, service_figures, zone_figures

STARTUP_TIMEOUT_S = 120.0
SAMPLES_FILE = "samples.csv"  # elapsed_s,pushes,mcap_bytes,service,pid,rss_mb,fds: one line per process sample
S_PER_PUSH_LIMIT = 3.0  # the longest a push may take on average before the soak gives up (it takes ~0.3 s)


def read_process(service: str, pid: int) -> ProcessReading | None:
    """Resident set size and open descriptors of one process; None when it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    rss_kb = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0)
    return ProcessReading(service, pid, rss_kb / 1024, fds)


class SoakWatch(ServiceStatusWatch):
    """What the driver hears: the launcher's view of each service and of the hub, and true box poses off the
    table."""

    def __init__(self, bus: Bus, lab: LabConfig) -> None:
        super().__init__(bus)
        self.lab = lab
        self.hub: HubStatus | None = None
        self.off_table = 0
        bus.subscribe(topics.HUB_STATUS, self._hub)
        bus.subscribe(topics.GROUND_TRUTH_POSE, self._truth)

    def _hub(self, status: HubStatus, key: str) -> None:
        with self.lock:
            self.hub = status

    def _truth(self, pose: ObjectPose, key: str) -> None:
        table = self.lab.cell.table
        if abs(pose.pose.x_m) > table.length_m / 2 or abs(pose.pose.y_m) > table.width_m / 2:
            with self.lock:
                self.off_table += 1

    def pids(self) -> dict[str, int]:
        with self.lock:
            pids = {name: s.pid for name, s in self.statuses.items() if s.pid is not None and name != "launcher"}
            if self.hub is not None and self.hub.pid is not None:
                pids["hub"] = self.hub.pid
            return pids

    def restarts(self) -> dict[str, int]:
        counts = super().restarts()
        with self.lock:
            if self.hub is not None and self.hub.restarts:
                counts["hub"] = self.hub.restarts
        return counts


class SoakDriver:
    def __init__(
        self, lab: LabConfig, out: Path, pushes: int, sample_period_s: float, progress: Callable[[int, str], None]
    ) -> None:
        self.lab, self.out, self.wanted, self.period_s, self.progress = lab, out, pushes, sample_period_s, progress
        self.samples: list[SoakSample] = []
        self.error = ""
        self.watch: SoakWatch | None = None  # made once the bus is open

    def run(self, stop: threading.Event) -> None:
        bus = lab_client(self.lab, "soak", OPERATOR_ROLE)
        try:
            bus.open(retry_for_s=30)
            with bus:
                self.watch = SoakWatch(bus, self.lab)
                self._soak(stop, self.watch)
        except (BusError, OSError, RuntimeError) as exc:
            self.error = str(exc)
        finally:
            stop.set()

    def _soak(self, stop: threading.Event, watch: SoakWatch) -> None:
        from services.tools.exploration.exploration_run import DatasetProgress

        services = self.lab.enabled_services()
        wait_until(lambda: watch.running(services), STARTUP_TIMEOUT_S, "the lab's start", period_s=0.2, stop=stop,
                   error=RuntimeError)  # fmt: skip
        dataset = self.out / "dataset"
        counts = DatasetProgress(dataset)
        started = time.monotonic()
        deadline = started + 60 + S_PER_PUSH_LIMIT * self.wanted
        n = 0
        while n < self.wanted:
            if stop.is_set():
                raise RuntimeError(f"stopped after {n} pushes")
            if time.monotonic() > deadline:
                raise RuntimeError(f"{n} of {self.wanted} pushes after {time.monotonic() - started:.0f} s")
            n = counts.counts().get("samples", 0) if (dataset / push_dataset.CARD_FILE).exists() else 0
            self._sample(time.monotonic() - started, n, watch)
            restarts = watch.restarts()
            self.progress(n, f"restarts {restarts}" if restarts else "")
            stop.wait(self.period_s)

    def _sample(self, elapsed_s: float, pushes: int, watch: SoakWatch) -> None:
        pids = {**watch.pids(), "launcher": os.getpid()}  # the supervisor and this driver
        readings = tuple(r for name, pid in sorted(pids.items()) if (r := read_process(name, pid)))
        mcap = sum(p.stat().st_size for p in self.out.rglob("*.mcap"))
        sample = SoakSample(elapsed_s, pushes, mcap, readings)
        self.samples.append(sample)
        with (self.out / SAMPLES_FILE).open("a") as f:  # kept as it goes: a soak cut short still has its curve
            for r in readings:
                f.write(f"{elapsed_s:.1f},{pushes},{mcap},{r.service},{r.pid},{r.rss_mb:.1f},{r.fds}\n")

    def figures(self) -> SoakFigures:
        dataset = self.out / "dataset"
        samples = push_dataset.read_samples(dataset) if (dataset / push_dataset.CARD_FILE).exists() else []
        return SoakFigures(
            wanted=self.wanted,
            samples=self.samples,
            zones=zone_figures(samples, self.lab.cell.zones, self.watch.off_table if self.watch else 0),
            restarts=self.watch.restarts() if self.watch else {},
            services=service_figures(self.samples, self.wanted),
            error=self.error,
        )


def run_soak(
    base: LabConfig, out: Path, pushes: int, sample_period_s: float, progress: Callable[[int, str], None]
) -> tuple[SoakFigures, Path]:
    """Run the soak's lab and sample it; returns the figures and the session folder."""
    from services.launcher.lab_run import run_lab_driven
    from services.tools.bench.soak_lab import write_soak_lab

    lab = write_soak_lab(base, out, pushes)
    driver = SoakDriver(lab, out, pushes, sample_period_s, progress)
    session, code = run_lab_driven(lab, driver.run)
    figures = driver.figures()
    if code != 0 and not figures.error:
        figures.error = "a service failed for good (see the session's combined.log)"
    return figures, session.directory
