"""The explorer in a real lab (launcher, recorder, sim, robot through ur_rtde, camera, explorer as processes on
loopback): `pushlab explore`'s runner fills a dataset that pandas reads and whose rows are the samples in the
session MCAP; kill -9 of the explorer, robot, camera or sim in the middle of a push loses no written sample and
duplicates none, and the exploration goes on to the pushes asked for; two robots feed one dataset."""

from __future__ import annotations

import threading
from pathlib import Path

import pandas as pd
import psutil
from rich.console import Console

from lab_config import load_lab_config
from protocols import codec, push_dataset, topics
from protocols.bus import Bus, BusEndpoints
from protocols.mcap_log import read_bus_messages
from protocols.messages import LogEvent, PushSample, ServiceStatus
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.service_processes import free_port, lab_file_text
from services.tools.exploration.exploration_run import ExploreOutcome, plan_robot_labs, run_exploration
from services.tools.exploration.farm import RobotLab


def _lab_file(tmp_path: Path, address: str) -> Path:
    sections = f"""
[launcher]
heartbeat_timeout_s = 2.0
restart_backoff_initial_s = 0.1
stop_timeout_s = 5.0
status_period_s = 0.2
[farm]
first_robot_address = "{address}"
[services.recorder]
flush_period_s = 0.2
[services.sim]
[services.robot]
[services.camera]
[services.explorer]
part_size_count = 4
"""
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "exptest", sections))
    return path


def _explore(tmp_path: Path, address: str, pushes: int, robots: int = 1) -> tuple[list[RobotLab], Path]:
    dataset = tmp_path / "dataset"
    labs, _ = plan_robot_labs(load_lab_config(_lab_file(tmp_path, address)), dataset, pushes, robots, tmp_path / "labs")
    return labs, dataset


def _logged(outcome: ExploreOutcome) -> tuple[dict[str, PushSample], list[ServiceStatus]]:
    """The samples of the session logs (the last copy of each id) and every service status."""
    samples: dict[str, PushSample] = {}
    statuses: list[ServiceStatus] = []
    for session in outcome.sessions:
        for path in sorted(Path(session).glob("*.mcap")):
            for m in read_bus_messages(path):
                if m.key.endswith("/explorer/push_sample"):
                    sample = codec.decode(PushSample, m.payload)
                    samples[sample.sample_id] = sample
                elif m.key.endswith("/launcher/service_status"):
                    statuses.append(codec.decode(ServiceStatus, m.payload))
    return samples, statuses


def _check_dataset(dataset: Path, outcome: ExploreOutcome, pushes: int, robots: tuple[str, ...] = ("r0",)) -> None:
    rows = push_dataset.read_samples(dataset)
    ids = [s.sample_id for s in rows]
    assert len(ids) == len(set(ids)) == pushes, f"{len(ids)} rows, {len(set(ids))} ids"
    for robot in robots:
        mine = sorted(i for i in ids if i.startswith(f"{robot}-"))
        assert mine == [f"{robot}-{n:06d}" for n in range(len(mine))], "no sample lost between written ones"
    logged, _ = _logged(outcome)
    assert {s.sample_id: s for s in rows} == logged, "the dataset's rows are the samples in the session logs"
    for s in rows:
        assert len(s.snapshot_files) == 3 and all(
            (dataset / f).read_bytes()[:2] == b"\xff\xd8" for f in s.snapshot_files
        )


def _pid_of(service: str, lab_file: Path) -> int | None:
    for proc in psutil.process_iter(["pid", "cmdline"]):
        cmd = proc.info["cmdline"] or []
        if f"services.{service}" in cmd and str(lab_file) in cmd:
            return int(proc.info["pid"])
    return None


class MidPushKiller:
    """Kills each service of `plan` in turn with SIGKILL, at the first push_started event after the dataset holds
    that step's number of samples (the lab has come back from the previous kill and pushed again by then)."""

    def __init__(self, robot: RobotLab, dataset: Path, plan: list[tuple[str, int]]) -> None:
        self.robot, self.dataset, self.plan = robot, dataset, list(plan)
        self.killed: dict[str, int] = {}
        self._armed = threading.Event()
        self._bus = lab_client(robot.lab, "killer", OPERATOR_ROLE)

    def __enter__(self) -> MidPushKiller:
        self._opener = threading.Thread(target=self._open, daemon=True)  # the hub comes up with the lab
        self._opener.start()
        return self

    def _open(self) -> None:
        self._bus.open(retry_for_s=90)
        self._bus.subscribe(topics.EVENT, self._on_event)
        self._armed.set()

    def __exit__(self, *exc: object) -> None:
        self._opener.join(timeout=100)
        if self._armed.is_set():
            self._bus.close()

    def _count(self) -> int:
        if not (self.dataset / push_dataset.CARD_FILE).exists():
            return 0
        return push_dataset.read_table(self.dataset).num_rows

    def _on_event(self, event: LogEvent, key: str) -> None:
        if not self.plan or event.event != "push_started" or self._count() < self.plan[0][1]:
            return
        service, _ = self.plan[0]
        pid = _pid_of(service, self.robot.path)
        if pid is not None:
            psutil.Process(pid).kill()
            self.killed[service] = pid
            self.plan.pop(0)


def _log_tails(outcome: ExploreOutcome, services: tuple[str, ...] = ("launcher", "explorer", "robot", "sim")) -> str:
    """The end of each service's log in the sessions: what a failure message needs to say why."""
    out = []
    for session in outcome.sessions:
        for name in services:
            for log in sorted(Path(session).glob(f"**/{name}.log")):
                out.append(f"\n--- {log.name}:\n" + "\n".join(log.read_text(errors="replace").splitlines()[-15:]))
    return "".join(out)


#: each service killed mid-push in turn, in one exploration: (service, samples in the dataset before its kill)
KILLS = [("explorer", 3), ("robot", 5), ("camera", 7), ("sim", 9)]


def test_kill_9_mid_push_of_each_service_in_turn_loses_no_sample_and_duplicates_none(tmp_path):
    pushes = 12
    labs, dataset = _explore(tmp_path, "127.0.0.32", pushes)
    with MidPushKiller(labs[0], dataset, KILLS) as killer:
        outcome = run_exploration(labs, dataset, pushes, Console(quiet=True), timeout_s=300, show_progress=False)
    logs = _log_tails(outcome)
    assert set(killer.killed) == {s for s, _ in KILLS}, f"killed {sorted(killer.killed)}; left {killer.plan}{logs}"
    assert outcome.samples == pushes, f"the exploration stopped after the kills: {outcome.samples}/{pushes}{logs}"
    _check_dataset(dataset, outcome, pushes)
    _, statuses = _logged(outcome)
    for service, _ in KILLS:
        assert max(s.restarts for s in statuses if s.service == service) >= 1, f"{service} was not restarted"


def test_two_robots_fill_one_dataset_pandas_reads_whose_rows_are_the_logs_and_meet_at_a_router(tmp_path):
    """Each robot's hub connects to the farm's router: a monitor there sees both robots' samples. The dataset
    pandas reads holds each robot's quota, and its rows are the samples of the two session logs."""
    router_endpoint = f"tcp/127.0.0.1:{free_port()}"
    path = _lab_file(tmp_path, "127.0.0.36")
    path.write_text(path.read_text().replace("[farm]\n", f'[farm]\nrouter_endpoint = "{router_endpoint}"\n'))
    dataset = tmp_path / "dataset"
    labs, _ = plan_robot_labs(load_lab_config(path), dataset, 8, 2, tmp_path / "labs")
    seen: set[str] = set()
    with Bus("farm", "router", BusEndpoints(listen=(router_endpoint,), mode="router")) as router:
        router.subscribe_raw("pushlab/*/explorer/push_sample", lambda key, payload: seen.add(key.split("/")[1]))
        outcome = run_exploration(labs, dataset, 8, Console(quiet=True), timeout_s=200, show_progress=False)
    assert seen == {"exptest-r0", "exptest-r1"}, seen
    assert outcome.samples == 8 and len(outcome.sessions) == 2 and outcome.exit_codes == [0, 0]
    _check_dataset(dataset, outcome, 8, robots=("r0", "r1"))
    frame = pd.read_parquet(dataset / push_dataset.SAMPLES_DIR)  # the writers closed: every row is in a part
    assert len(frame) == 8 and set(frame["zone"]) <= {"inner", "safety"}
    assert frame["distance_m"].between(0.005, 0.03).all()  # protocol 2
    card = push_dataset.read_card(dataset)
    assert card.counts["samples"] == 8 and card.config["explorer"]["protocol"] == 2
    assert card.counts["robot_r0"] == card.counts["robot_r1"] == 4
    from services.explorer.report import write_explore_report

    report = write_explore_report(dataset)
    assert all(f.stat().st_size > 10_000 for f in report.figures) and report.counts["samples"] == 8
    assert report.coverage.pushes == 8 and report.coverage.inner_cells == 16
