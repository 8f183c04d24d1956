"""`pushlab bench hosts`: exploration with each robot's cell (sim, robot, camera) on a machine of its own, as
network-namespace hosts of this machine (`services/tools/netns_hosts.py`), against one robot with everything on
this machine, in the same run. This machine has 2 cores, so a farm's wall throughput here is capped by them; what
carries over to real machines is the cost: CPU-seconds per push (every process of the phase, from the kernel's
accounting of each child tree: `os.wait4`), split by machine, and the hub's CPU per message it routed. From those
the bench projects the throughput of N machines, and prints what that projection assumes."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import psutil
import tomli_w

from lab_config import DEFAULT_CONFIG, load_lab_config
from protocols import codec, push_dataset
from protocols.mcap_log import read_bus_messages
from protocols.messages import TransitReport
from services.runtime.bounded_wait import wait_until
from services.runtime.goal_line import Goal
from services.tools.exploration.farm import shares
from services.tools.netns_hosts import NetnsHosts, unavailable

HUB_PORT = 7447
REMOTE_PORT = 7448
SAMPLE_S = 0.5  # the hub processes' CPU is sampled this often (they end with their launcher)
JOIN_FILES_S = 120.0  # the explore command writes each robot's lab file and host bundle within this


@dataclass
class Phase:
    """One exploration: its samples, wall time and CPU-seconds by machine."""

    name: str
    robots: int
    pushes: int
    wall_s: float
    cpu_s: dict[str, float]
    hub_cpu_s: float
    messages: int
    rate_per_hour: float
    duplicates: int
    missing: int
    exit_codes: dict[str, int] = field(default_factory=dict)
    #: CPU-seconds per push in the steady part (between 20 % and 90 % of the samples), by machine: start-up
    #: (imports, the sim's model, the renderer) is paid once per lab and would weigh on a short run
    steady_cpu_per_push_s: dict[str, float] = field(default_factory=dict)

    @property
    def cpu_per_push_s(self) -> float:
        return sum(self.cpu_s.values()) / self.pushes if self.pushes else float("inf")

    @property
    def steady_per_push_s(self) -> float:
        return sum(self.steady_cpu_per_push_s.values()) if self.steady_cpu_per_push_s else float("nan")

    @property
    def hub_cpu_per_message_s(self) -> float:
        return self.hub_cpu_s / self.messages if self.messages else float("nan")

    def cpu_per_push_on(self, machine: str) -> float:
        return self.cpu_s.get(machine, 0.0) / self.pushes if self.pushes else float("inf")


def tree_cpu_s(pid: int) -> float:
    """CPU-seconds of a live process tree so far: each live process's own and its reaped children's."""
    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0.0
    total = 0.0
    for proc in procs:
        try:
            t = proc.cpu_times()
            total += t.user + t.system + t.children_user + t.children_system
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return total


class SteadyCost:
    """(samples, CPU-seconds per machine) snapshots while a phase runs; the cost per push between 20 % and 90 % of
    the samples."""

    def __init__(self, dataset: Path, pushes: int) -> None:
        self.dataset = dataset
        self.pushes = pushes
        self.roots: dict[str, int] = {}
        self.snapshots: list[tuple[int, dict[str, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="steady-cost", daemon=True)

    def __enter__(self) -> SteadyCost:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _run(self) -> None:
        from services.tools.exploration.exploration_run import DatasetProgress

        progress = DatasetProgress(self.dataset)
        while not self._stop.wait(SAMPLE_S):
            if not (self.dataset / push_dataset.CARD_FILE).exists():
                continue
            n = progress.counts().get("samples", 0)
            self.snapshots.append((n, {m: tree_cpu_s(pid) for m, pid in dict(self.roots).items()}))

    def per_push_s(self) -> dict[str, float]:
        start = next((s for s in self.snapshots if s[0] >= 0.2 * self.pushes), None)
        end = next((s for s in self.snapshots if s[0] >= 0.9 * self.pushes), None)
        if start is None or end is None or end[0] <= start[0]:
            return {}
        return {m: (end[1].get(m, 0.0) - start[1].get(m, 0.0)) / (end[0] - start[0]) for m in end[1]}


class HubSampler:
    """The CPU time of every hub router process (`services.launcher.hub`) under `marker` (a path in its command
    line), as last seen: a hub's time ends with it, so it is read while it runs."""

    def __init__(self, marker: str) -> None:
        self.marker = marker
        self.seen: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hub-sampler", daemon=True)

    def __enter__(self) -> HubSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        while not self._stop.wait(SAMPLE_S):
            for proc in psutil.process_iter(["pid", "cmdline"]):
                cmd = proc.info["cmdline"] or []
                if "services.launcher.hub" in cmd and any(self.marker in c for c in cmd):
                    try:
                        t = proc.cpu_times()
                        self.seen[proc.pid] = t.user + t.system
                    except (psutil.NoSuchProcess, psutil.AccessDenied):
                        continue

    @property
    def total_s(self) -> float:
        return sum(self.seen.values())


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "services.tools.cli", *args]


def wait_with_usage(proc: subprocess.Popen, timeout_s: float) -> tuple[int, float]:
    """Reap `proc` (bounded; killed past `timeout_s`) and return its exit code and the CPU-seconds of its whole
    tree (its own and its reaped descendants', as the kernel accounts them)."""
    deadline = time.monotonic() + timeout_s
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid == proc.pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return proc.returncode, usage.ru_utime + usage.ru_stime
        if time.monotonic() > deadline:
            proc.kill()
            deadline = time.monotonic() + 30
        time.sleep(0.1)


def _lab_file(base: Path, work: Path, hosts: NetnsHosts | None, robots: int, transport: str = "tls") -> Path:
    """The bench's lab: the base file with its runs and secrets in `work`; with hosts, the hub's way in on ops's
    address and one `[hosts.cell<i>]` per robot."""
    raw = tomllib.loads(base.read_text())
    raw["lab"]["runs_dir"] = str(work / "runs")
    bus = raw.setdefault("bus", {})
    bus["secrets_dir"] = str(work / "secrets")
    bus["hub_endpoint"] = f"tcp/127.0.0.1:{HUB_PORT}"
    if hosts is not None:
        ops = hosts.address["ops"]
        bus["remote_listen_endpoint"] = f"{transport}/{ops}:{REMOTE_PORT}"
        raw.setdefault("launcher", {})["host_name"] = "ops"
        raw["hosts"] = {f"cell{i}": {"hub_endpoint": f"{transport}/{ops}:{REMOTE_PORT}"} for i in range(robots)}
    path = work / "lab.toml"
    path.write_text(tomli_w.dumps(raw))
    return path


def _samples(dataset: Path, quotas: dict[str, int]) -> tuple[int, int, int, float]:
    """(samples, duplicates, missing, pushes per hour from the first push's start to the last one's end)."""
    rows = push_dataset.read_samples(dataset)
    ids = [s.sample_id for s in rows]
    duplicates = len(ids) - len(set(ids))
    missing = 0
    for robot, quota in quotas.items():
        mine = sorted({i for i in ids if i.startswith(f"{robot}-")})
        missing += max(0, quota - len(mine)) + sum(1 for n, i in enumerate(mine) if i != f"{robot}-{n:06d}")
    span_s = (max(s.push_finished_ns for s in rows) - min(s.push_started_ns for s in rows)) / 1e9 if rows else 0.0
    rate = (len(rows) - 1) * 3600 / span_s if span_s > 0 else 0.0
    return len(rows), duplicates, missing, rate


def _bundles(runs: Path, robots: int) -> list[Path] | None:
    """The host bundles `pushlab explore` wrote beside its robot lab files, once there are `robots` of them."""
    found = sorted(runs.glob("explore-*/lab-r*-cell*.json"))
    return found if len(found) >= robots else None


def _messages(runs: Path) -> int:
    """What the recorders received, by their last transit report (one per robot lab)."""
    total = 0
    for session in sorted(p for p in runs.iterdir() if p.is_dir()):
        last: TransitReport | None = None
        for path in sorted(session.glob("*.mcap")):
            for m in read_bus_messages(path):
                if m.key.endswith("/recorder/transit"):
                    last = codec.decode(TransitReport, m.payload)
        total += last.received_count if last is not None else 0
    return total


def _pinned(cores: set[int] | None) -> Callable[[], None] | None:
    """A child's pre-exec that keeps it (and all it starts) on `cores`: a host with CPUs of its own."""
    if cores is None:
        return None
    return lambda: os.sched_setaffinity(0, cores)


def run_phase(
    base: Path,
    work: Path,
    robots: int,
    pushes: int,
    hosts: NetnsHosts | None,
    log: Callable[[str], None],
    pin: bool = False,
    transport: str = "tls",
) -> Phase:
    """`pushlab explore` of `pushes` with `robots` robots: on this machine, or with the launcher in host `ops`
    and robot i's cell in host `cell<i>` (its agent started with the files the explore command exports). `pin`:
    one robot alone is kept on core 0, and in a farm cell i on core i (each robot's cell has one core of its own,
    as on a machine of its own; ops shares them all)."""
    cores = os.cpu_count() or 1
    work.mkdir(parents=True)
    lab_file = _lab_file(base, work, hosts, robots, transport)
    dataset = work / "dataset"
    argv = _cli("explore", str(lab_file), "--pushes", str(pushes), "--out", str(dataset), "--robots", str(robots))
    timeout_s = 120.0 + pushes * 6.0
    started = time.monotonic()
    agents: dict[str, subprocess.Popen] = {}
    machine = "ops" if hosts else "this machine"
    with (
        HubSampler(str(work)) as hubs,
        SteadyCost(dataset, pushes) as steady,
        (work / "explore.out").open("w") as out,
    ):
        alone = _pinned({0}) if pin and hosts is None else None
        explore = subprocess.Popen(
            hosts.command("ops", argv) if hosts else argv, stdout=out, stderr=subprocess.STDOUT, preexec_fn=alone
        )
        steady.roots[machine] = explore.pid
        if hosts is not None:
            runs = work / "runs"
            found = wait_until(lambda: _bundles(runs, robots), JOIN_FILES_S, "the explore command's host bundles")
            bundles: list[Path] = found if isinstance(found, list) else []
            for bundle in bundles:
                lab_r, host = bundle.stem.rsplit("-", 1)
                join = _cli("host", "join", "--config", str(bundle.with_name(f"{lab_r}.toml")), "--host", host,
                            "--credentials", str(bundle))  # fmt: skip
                agent_out = (work / f"agent-{host}.out").open("w")
                core = _pinned({int(host.removeprefix("cell")) % cores}) if pin else None
                agents[host] = subprocess.Popen(
                    hosts.command(host, join), stdout=agent_out, stderr=subprocess.STDOUT, preexec_fn=core
                )
                steady.roots[host] = agents[host].pid
                log(f"  {host}: agent pid {agents[host].pid} ({bundle.name})")
        code, ops_cpu = wait_with_usage(explore, timeout_s)
        wall = time.monotonic() - started
        cpu = {machine: ops_cpu}
        codes = {"explore": code}
        for host, agent in agents.items():
            codes[host], cpu[host] = wait_with_usage(agent, 120.0)
    quotas = {f"r{i}": share for i, share in enumerate(shares(pushes, robots))}
    n, duplicates, missing, rate = _samples(dataset, quotas)
    where = ", a core per cell" if pin and hosts else (", on one core" if pin else "")
    phase = Phase(
        name=(f"farm of {robots} hosts" if hosts else "one robot, this machine") + where, robots=robots, pushes=n,
        wall_s=wall, cpu_s=cpu, hub_cpu_s=hubs.total_s, messages=_messages(work / "runs"), rate_per_hour=rate,
        duplicates=duplicates, missing=missing, exit_codes=codes, steady_cpu_per_push_s=steady.per_push_s(),
    )  # fmt: skip
    # said as it ends: a bench of many phases that fails late still shows what it measured
    log(f"  {phase.pushes} pushes in {wall:.0f} s, {rate:,.0f}/h, steady {phase.steady_per_push_s:.3f} CPU-s a push")
    return phase


@dataclass
class HostsBench:
    """`one`: one robot with the whole machine; `farms`: farms of hosts sharing it (2 cores: each robot of a farm of
    2 runs at half speed, and what costs by the second, heartbeats, streams, the sim's clock, weighs twice per
    push). `pairs`: one robot on one core, then a farm of 2 with a core per cell, alternated: the like-for-like
    comparison of what a farm of machines costs per push; alternated because this machine's speed drifts (a
    shared VM: the same run measured 0.44 and 0.94 CPU-s per push an hour apart)."""

    one: Phase | None  # run only with farms sharing the cores (their baseline)
    farms: list[Phase]
    pairs: list[tuple[Phase, Phase]]
    cores: int

    @property
    def phases(self) -> list[Phase]:
        return [*([self.one] if self.one else []), *self.farms, *(p for pair in self.pairs for p in pair)]

    @property
    def robot_rate_per_hour(self) -> float:
        """One robot alone: with the whole machine when measured, else on one core (a smaller machine)."""
        if self.one is not None:
            return self.one.rate_per_hour
        return statistics.median(o.rate_per_hour for o, _ in self.pairs) if self.pairs else 0.0

    def farm_ratio(self, robots: int) -> float | None:
        farm = next((f for f in self.farms if f.robots == robots), None)
        if farm is None or self.one is None or not self.one.steady_per_push_s > 0:
            return None
        return farm.steady_per_push_s / self.one.steady_per_push_s

    def pair_ratios(self) -> list[float]:
        return [f.steady_per_push_s / o.steady_per_push_s for o, f in self.pairs if o.steady_per_push_s > 0]

    def projection(self, machines: int) -> tuple[float, str]:
        """Pushes per hour of `machines` robot machines and one hub machine, each with this machine's cores."""
        robot_rate = self.robot_rate_per_hour
        farms = [f for _, f in self.pairs] or self.farms
        ops = [f.steady_cpu_per_push_s.get("ops", f.cpu_per_push_on("ops")) for f in farms]
        if not ops:
            return machines * robot_rate, "no farm measured"
        ops_cost = statistics.median(ops)  # the hub machine's CPU per push, all robots together
        hub_capacity = self.cores * 3600 / ops_cost if ops_cost > 0 else float("inf")
        return min(machines * robot_rate, hub_capacity), f"hub machine saturates at {hub_capacity:,.0f} pushes/h"

    def judge(self, goal: Goal) -> None:
        ratios = self.pair_ratios()
        ratio = statistics.median(ratios) if ratios else None
        each = ", ".join(f"{r:.2f}" for r in ratios)
        shown = f"farm of 2, a core per cell: {ratio:.2f}x one robot on one core (median of {each})" if ratio else "-"
        goal.judge("cpu_ratio", ratio, shown)
        faults = sum(p.duplicates + p.missing for p in self.phases)
        goal.judge("sample_faults", faults, f"{faults} duplicate or lost samples in {len(self.phases)} runs")
        failed = {p.name: c for p in self.phases for k, c in p.exit_codes.items() if c != 0}
        goal.require("every explore and agent exited 0", not failed, f"exit codes {failed}" if failed else "exit 0")


def run_hosts_bench(
    pushes: int,
    farm_pushes: int,
    sizes: tuple[int, ...],
    repeats: int,
    log: Callable[[str], None],
    config: Path = DEFAULT_CONFIG,
    transport: str = "tls",
) -> HostsBench:
    """`transport`: how the hosts reach the hub, tls (the lab's way: mTLS) or tcp (no encryption: what TLS costs)."""
    why = unavailable()
    if why is not None:
        raise RuntimeError(f"bench hosts: {why}")
    load_lab_config(config)  # a broken base file fails here, named
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="pushlab-hosts-bench-") as tmp:
        work = Path(tmp)

        def farm(robots: int, pin: bool, name: str) -> Phase:
            where = ", cell i on core i" if pin else ", sharing the cores"
            log(f"a farm of {robots} hosts (ops + cell0..cell{robots - 1}{where}): {farm_pushes} pushes")
            with NetnsHosts(("ops", *(f"cell{i}" for i in range(robots)))) as hosts:
                return run_phase(config, work / name, robots, farm_pushes, hosts, log, pin=pin, transport=transport)

        def alone(r: int) -> Phase:
            log(f"pair {r + 1}/{repeats}: one robot on one core, {pushes} pushes")
            return run_phase(config, work / f"one-core-{r}", 1, pushes, None, log, pin=True)

        pairs = []
        for r in range(repeats if cores >= 2 else 0):
            # ABBA: which runs first alternates, so a machine that speeds up or slows down over the bench weighs on
            # both sides alike
            if r % 2 == 0:
                one_core = alone(r)
                pairs.append((one_core, farm(2, True, f"farm2-pinned-{r}")))
            else:
                farmed = farm(2, True, f"farm2-pinned-{r}")
                pairs.append((alone(r), farmed))
        one = None
        if sizes:
            log(f"one robot, everything on this machine: {pushes} pushes")
            one = run_phase(config, work / "one", 1, pushes, None, log)
        farms = [farm(robots, False, f"farm{robots}") for robots in sizes]
    return HostsBench(one, farms, pairs, cores)
