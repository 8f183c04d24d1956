"""`pushlab explore`: the robots' labs run on threads (each a launcher with its services), a progress bar fed by
the dataset itself (what is on disk is what counts), and a clean stop when the dataset holds the pushes asked
for, on Ctrl-C, or when every lab has ended."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from lab_config import LabConfig
from protocols import push_dataset
from protocols.messages import PushSample
from services.runtime.stop_signals import stop_on_signals
from services.tools.exploration.farm import RobotLab, shares, write_robot_labs

POLL_S = 0.2
#: after the dataset holds the pushes asked for, how long each explorer gets to finish (publish its last sample,
#: flush its journal into a part) before its lab is stopped anyway
FINISH_TIMEOUT_S = 60.0


@dataclass
class ExploreOutcome:
    samples: int
    wanted: int
    #: samples that arrived after the first new one, and the wall time they took (start-up excluded)
    steady_samples: int
    steady_s: float
    counts: dict[str, int]
    sessions: list[Path] = field(default_factory=list)
    exit_codes: list[int] = field(default_factory=list)

    @property
    def pushes_per_hour(self) -> float:
        return self.steady_samples * 3600.0 / self.steady_s if self.steady_s > 0 else 0.0


def _robot_counts(folder: Path) -> dict[str, int]:
    if not (folder / push_dataset.CARD_FILE).exists():
        return {}
    return push_dataset.sample_counts(push_dataset.read_table(folder))


class DatasetProgress:
    """The dataset's counts, cheaply and often: a part never changes once written, so each is read once; only
    the journals (at most a part's worth of lines each) are read every time."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._parts: dict[Path, tuple[set[str], dict[str, int]]] = {}

    def counts(self) -> dict[str, int]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        for path in push_dataset.part_files(self.folder):
            if path not in self._parts:
                table = pq.read_table(path, schema=push_dataset.SCHEMA)
                self._parts[path] = (set(table.column("sample_id").to_pylist()), push_dataset.sample_counts(table))
        known = set().union(*(ids for ids, _ in self._parts.values())) if self._parts else set()
        journal = [
            s for path in push_dataset.journal_files(self.folder) for s in _journal(path) if s.sample_id not in known
        ]
        total: dict[str, int] = {}
        tables = [c for _, c in self._parts.values()]
        if journal:
            rows = [push_dataset.sample_row(s) for s in journal]
            tables.append(push_dataset.sample_counts(pa.Table.from_pylist(rows, schema=push_dataset.SCHEMA)))
        for c in tables:
            for k, v in c.items():
                total[k] = total.get(k, 0) + v
        return total


def explorer_finished(folder: Path, robot: RobotLab, counts: dict[str, int]) -> bool:
    """The robot's explorer is done: its quota is in the dataset (or it left a stop note: it ended early by the
    learner's stopping rule) and its journal is flushed into a part, which it does only after publishing its last
    sample (so the session log holds every row)."""
    journal = push_dataset.journal_file(folder, robot.robot_id)
    flushed = not journal.exists() or journal.stat().st_size == 0
    stopped = push_dataset.read_stop_note(folder, robot.robot_id) is not None  # ended early, by its rule
    return (counts.get(f"robot_{robot.robot_id}", 0) >= robot.quota or stopped) and flushed


def _journal(path: Path) -> list[PushSample]:
    try:
        return push_dataset.read_journal(path)
    except push_dataset.DatasetFormatError:
        return []  # being rewritten this instant: next poll


def _steady_window(history: list[tuple[float, int, list[int]]]) -> dict[str, Any]:
    """Samples and wall time while every robot was producing: from the first poll at which each robot had
    written a new sample (start-up excluded) to the first at which one had written its last (a robot running on
    alone after another finished is not the farm's rate). For one robot: its first sample to its last."""
    if not history:
        return {"steady_samples": 0, "steady_s": 0.0}
    first, finals = history[0][2], history[-1][2]  # a continued dataset starts above 0
    begun = next((h for h in history if all(c > c0 for c, c0 in zip(h[2], first, strict=True))), None)
    ended = next((h for h in history if any(c >= f for c, f in zip(h[2], finals, strict=True))), None)
    if begun is None or ended is None or ended[0] <= begun[0]:
        return {"steady_samples": 0, "steady_s": 0.0}
    return {"steady_samples": ended[1] - begun[1], "steady_s": ended[0] - begun[0]}


def plan_robot_labs(
    lab: LabConfig,
    dataset: Path,
    pushes: int,
    robots: int,
    work_dir: Path,
    *,
    protocol: int | None = None,
    real_time_factor: float | None = None,
    seed: int = 1,
    runs_dir: Path | None = None,
) -> tuple[list[RobotLab], int]:
    """Each robot's lab file, with a quota that brings the dataset to `pushes` samples (a dataset that already
    has some is continued). Returns the labs and how many samples the dataset had."""
    if (dataset / push_dataset.CARD_FILE).exists():
        card = push_dataset.read_card(dataset)
        explorer = lab.services.get("explorer")
        wanted = protocol or getattr(explorer, "protocol", 2)
        if (card.protocol, card.object_variant) != (wanted, lab.cell.box.variant):
            raise ValueError(
                f"{dataset} holds protocol {card.protocol} / object {card.object_variant} samples; this lab explores "
                f"protocol {wanted} / object {lab.cell.box.variant}: give another --out"
            )
    counts = _robot_counts(dataset)
    have = counts.get("samples", 0)
    extra = shares(max(0, pushes - have), robots)
    quotas = [counts.get(f"robot_r{i}", 0) + extra[i] for i in range(robots)]
    labs = write_robot_labs(
        lab,
        work_dir,
        quotas,
        dataset_dir=dataset,
        protocol=protocol,
        real_time_factor=real_time_factor,
        seed=seed,
        runs_dir=runs_dir,
    )
    return labs, have


def run_exploration(
    labs: list[RobotLab],
    dataset: Path,
    pushes: int,
    console: Console,
    *,
    timeout_s: float | None = None,
    show_progress: bool = True,
) -> ExploreOutcome:
    from services.launcher.lab_run import run_lab

    stop = threading.Event()
    results: list[tuple[Path, int]] = []
    lock = threading.Lock()

    def one_lab(robot: RobotLab) -> None:
        session, code = run_lab(
            robot.lab, console=Console(quiet=True), echo_logs=False, stop=stop, handle_signals=False
        )
        with lock:
            results.append((session.directory, code))

    restore_signals = stop_on_signals(stop)
    threads = [threading.Thread(target=one_lab, args=(r,), name=f"lab-{r.robot_id}", daemon=True) for r in labs]
    started = time.monotonic()
    start_count = _robot_counts(dataset).get("samples", 0)
    counts: dict[str, int] = {}
    watch = DatasetProgress(dataset)
    history: list[tuple[float, int, list[int]]] = []
    finished_by: float | None = None
    try:
        for t in threads:
            t.start()
        with Progress(
            TextColumn("[bold]exploring[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TextColumn("{task.fields[zones]}"),
            TimeRemainingColumn(),
            console=console,
            disable=not show_progress,
            transient=False,
        ) as progress:
            task = progress.add_task("pushes", total=pushes, completed=start_count, rate="", zones="")
            while not stop.is_set():
                counts = watch.counts() if (dataset / push_dataset.CARD_FILE).exists() else {}
                n = counts.get("samples", 0)
                now = time.monotonic()
                history.append((now, n, [counts.get(f"robot_{r.robot_id}", 0) for r in labs]))
                steady = _steady_window(history)
                rate = f"{steady['steady_samples'] * 3600 / steady['steady_s']:,.0f}/h" if steady["steady_s"] else ""
                zones = (
                    f"inner {counts.get('zone_inner', 0)} safety {counts.get('zone_safety', 0)} | "
                    f"interventions {counts.get('interventions', 0)} rejections {counts.get('rejections', 0)}"
                )
                progress.update(task, completed=n, rate=rate, zones=zones)
                if n >= pushes or all(explorer_finished(dataset, r, counts) for r in labs):
                    finished_by = finished_by or now + FINISH_TIMEOUT_S
                    if now >= finished_by or all(explorer_finished(dataset, r, counts) for r in labs):
                        break
                if not any(t.is_alive() for t in threads):
                    break
                if timeout_s is not None and now - started > timeout_s:
                    break
                stop.wait(POLL_S)
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=60)
        restore_signals()
    if (dataset / push_dataset.CARD_FILE).exists():
        counts = push_dataset.refresh_card_counts(dataset)
    n = counts.get("samples", 0)
    return ExploreOutcome(
        samples=n,
        wanted=pushes,
        **_steady_window(history),
        counts=counts,
        sessions=[d for d, _ in results],
        exit_codes=[c for _, c in results],
    )
