"""One lab session across three hosts, each a network namespace of this machine (`services/tools/netns_hosts.py`): `ops`
runs the launcher, its hub and the recorder; `cell` the sim, robot and camera; `brain` the explorer, learner and
planner, each host's part started by its own agent (`pushlab host join`) with its exported credentials, over TLS
to the hub's address on the bridge. The lab explores; `brain`'s link goes down for 10 s and up again and the lab
goes on without a restart; `pushlab train` on brain makes a model the planner loads; `pushlab execute` from ops
reaches an MPC goal; the `cell` agent is killed with SIGKILL (its services end with it, the launcher reports the
host lost) and a new agent brings them back; Ctrl-C of the launcher stops every host. Afterwards: every push
sample in the dataset once, the session MCAP's samples are the dataset's."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocols import codec, push_dataset
from protocols.mcap_log import read_bus_messages
from protocols.messages import PushSample, TransitReport
from services.tools.netns_hosts import NetnsHosts, unavailable
from tests.helpers import PYTHON, REPO, needs, wait_for

pytestmark = pytest.mark.integration
PUSHES = 16
PARTITION_AT_ROWS = 6
PARTITION_S = 10.0  # the partition
SIM_ADDRESS = "127.0.0.2"  # inside cell: its own loopback


def _lab_text(tmp: Path, ops: str) -> str:
    remote = f"tls/{ops}:7448"
    return f"""
[lab]
lab_id = "mh"
runs_dir = "{tmp / "runs"}"

[bus]
hub_endpoint = "tcp/127.0.0.1:7447"
remote_listen_endpoint = "{remote}"
secrets_dir = "{tmp / "secrets"}"

[launcher]
host_name = "ops"
heartbeat_timeout_s = 2.0
restart_backoff_initial_s = 0.1
stop_timeout_s = 5.0
status_period_s = 0.2
hub_reconnect_timeout_s = 20.0

[hosts.cell]
hub_endpoint = "{remote}"
description = "the PC wired to the UR5"
clock_period_s = 2.0

[hosts.brain]
hub_endpoint = "{remote}"
description = "the machine with the GPU"

[services.recorder]
flush_period_s = 0.2

[services.sim]
host = "cell"
real_time_factor_ratio = 0.0
[services.sim.rtde]
host = "{SIM_ADDRESS}"
[services.sim.camera]
frame_rate_hz = 0.0

[services.robot]
host = "cell"
arm_host = "{SIM_ADDRESS}"

[services.camera]
host = "cell"

[services.explorer]
host = "brain"
dataset_dir = "{tmp / "dataset"}"
pushes_count = {PUSHES}
part_size_count = 4
push_timeout_s = 20.0

[services.learner]
host = "brain"
models_dir = "{tmp / "models"}"

[services.planner]
host = "brain"
max_pushes_count = 40
"""


@pytest.fixture
def hosts() -> Iterator[NetnsHosts]:
    needs(unavailable())
    with NetnsHosts(("ops", "cell", "brain")) as made:
        yield made


def _cli(*args: str) -> list[str]:
    return [PYTHON, "-m", "services.tools.cli", *args]


def _start(hosts: NetnsHosts, host: str, argv: list[str], log: Path) -> subprocess.Popen:
    out = log.open("a")
    return subprocess.Popen(hosts.command(host, argv), cwd=REPO, stdout=out, stderr=subprocess.STDOUT)


def _launcher_log(tmp: Path) -> str:
    return "\n".join(p.read_text() for p in (tmp / "runs").glob("*/logs/combined.log"))


def _host_log(tmp: Path, host: str, service: str) -> str:
    return "\n".join(p.read_text() for p in (tmp / "runs").glob(f"*/hosts/{host}/logs/{service}.log"))


def _rows(dataset: Path) -> int:
    if not (dataset / push_dataset.CARD_FILE).exists():
        return 0
    return len(push_dataset.read_samples(dataset))


def _netns_pids(hosts: NetnsHosts, host: str) -> set[int]:
    done = subprocess.run(["ip", "netns", "pids", hosts.namespace[host]], capture_output=True, text=True, timeout=10)
    return {int(p) for p in done.stdout.split()}


def test_three_hosts_explore_survive_a_partition_train_reach_a_goal_and_outlive_an_agents_sigkill(hosts, tmp_path):
    lab_file = tmp_path / "lab.toml"
    lab_file.write_text(_lab_text(tmp_path, hosts.address["ops"]))
    subprocess.run(_cli("keys", "--config", str(lab_file)), cwd=REPO, check=True, capture_output=True, timeout=60)
    bundles = {}
    for host in ("cell", "brain"):
        bundles[host] = tmp_path / f"{host}.json"
        subprocess.run(_cli("keys", "--config", str(lab_file), "--export", f"host:{host}", str(bundles[host])),
                       cwd=REPO, check=True, capture_output=True, timeout=60)  # fmt: skip

    def agent(host: str) -> subprocess.Popen:
        argv = _cli("host", "join", "--config", str(lab_file), "--host", host, "--credentials", str(bundles[host]))
        return _start(hosts, host, argv, tmp_path / f"agent-{host}.out")

    dataset = tmp_path / "dataset"
    launcher = _start(hosts, "ops", _cli("up", str(lab_file), "--quiet"), tmp_path / "launcher.out")
    agents = {"cell": agent("cell"), "brain": agent("brain")}
    try:
        wait_for(lambda: "host brain joined" in _launcher_log(tmp_path), 120, "brain's agent to join")
        wait_for(lambda: _rows(dataset) >= PARTITION_AT_ROWS, 300, f"{PARTITION_AT_ROWS} explored pushes")

        # brain's link down for 10 s: its services unreachable, then back without a restart of the lab
        hosts.link("brain", up=False)
        down_at = time.monotonic()
        wait_for(lambda: "host brain lost" in _launcher_log(tmp_path), 10, "the launcher to lose brain")
        time.sleep(max(0.0, PARTITION_S - (time.monotonic() - down_at)))  # the partition itself lasts 10 s
        hosts.link("brain", up=True)
        wait_for(lambda: "host brain back after" in _launcher_log(tmp_path), 60, "brain back")
        # what brain published into the partition never arrived: counted by the recorder, in the launcher's log
        wait_for(lambda: "lost in transit so far" in _launcher_log(tmp_path), 30, "the recorder's count of losses")
        wait_for(lambda: _rows(dataset) >= PUSHES, 600, f"all {PUSHES} pushes explored after the partition")
        # none of brain's services was taken for hung: their silence was the link's
        assert not re.search(r"on brain: \w+ -> restarting", _launcher_log(tmp_path)), _launcher_log(tmp_path)

        # a model trained on brain: its learner announces it, its planner loads it; an MPC goal from ops
        train = subprocess.run(
            hosts.command("brain", _cli("train", str(dataset), "--config", str(lab_file), "--models", "analytic",
                                        "--out", str(tmp_path / "models"))),
            cwd=REPO, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert train.returncode == 0, train.stdout + train.stderr
        wait_for(lambda: "event model_loaded" in _host_log(tmp_path, "brain", "planner"), 60, "the planner's model")
        execute = subprocess.run(
            hosts.command("ops", _cli("execute", "--config", str(lab_file), "--goal", "0.0,0.0,0.0",
                                      "--max-pushes", "40", "--timeout-s", "400")),
            cwd=REPO, capture_output=True, text=True, timeout=420,
        )  # fmt: skip
        (tmp_path / "execute.out").write_text(execute.stdout + execute.stderr)
        assert execute.returncode == 0 and "reached the goal" in execute.stdout, execute.stdout + execute.stderr
        pushes = int(re.search(r"reached the goal; (\d+) pushes", execute.stdout).group(1))  # type: ignore[union-attr]
        assert pushes >= 1, execute.stdout  # the box was moved there, not found there

        # the cell agent killed -9: its services end with it, the host is reported lost, a new agent brings them
        cell_before = _netns_pids(hosts, "cell")
        assert len(cell_before) >= 4, cell_before  # the agent, sim (and its RTDE server), robot, camera
        killed = time.monotonic()
        agents["cell"].send_signal(signal.SIGKILL)
        agents["cell"].wait(timeout=10)
        wait_for(lambda: "host cell lost" in _launcher_log(tmp_path), 10, "the launcher to lose cell")
        lost_after_s = time.monotonic() - killed
        assert lost_after_s <= 2.0 + 1.5, lost_after_s  # its heartbeat timeout, a status period, the poll
        wait_for(lambda: not _netns_pids(hosts, "cell"), 30, "no process left on cell")
        agents["cell"] = agent("cell")
        wait_for(lambda: "its agent restarted" in _launcher_log(tmp_path), 120, "the new cell agent to join")
        wait_for(lambda: len(re.findall(r"camera on cell: starting -> running", _launcher_log(tmp_path))) >= 2,
                 180, "cell's services back")  # fmt: skip
    finally:
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(timeout=120)
        finally:
            for proc in (launcher, *agents.values()):
                if proc.poll() is None:
                    proc.kill()
                    proc.wait(timeout=10)
    out = (tmp_path / "launcher.out").read_text()
    assert launcher.returncode == 0, out[-3000:]
    for host, proc in agents.items():
        text = (tmp_path / f"agent-{host}.out").read_text()
        assert proc.returncode == 0, text[-3000:]
        assert "the launcher stops the lab" in text
    assert not _netns_pids(hosts, "cell") and not _netns_pids(hosts, "brain")
    assert "host brain was lost" in _launcher_log(tmp_path) and "host cell was lost" in _launcher_log(tmp_path)

    rows = push_dataset.read_samples(dataset)
    ids = [s.sample_id for s in rows]
    assert len(ids) == len(set(ids)) == PUSHES and ids == sorted(ids)
    logged: dict[str, PushSample] = {}
    transit: TransitReport | None = None
    for path in sorted((tmp_path / "runs").glob("*/*.mcap")):
        for m in read_bus_messages(path):
            if m.key.endswith("/explorer/push_sample"):
                sample = codec.decode(PushSample, m.payload)
                logged[sample.sample_id] = sample
            elif m.key.endswith("/recorder/transit"):
                transit = codec.decode(TransitReport, m.payload)
    assert set(logged) <= set(ids)
    assert transit is not None and transit.lost_count > 0 and {h.host for h in transit.hosts} == {"cell", "brain"}
    assert any("/explorer/" in k.key for k in transit.keys), transit.keys
    mcap = sorted((tmp_path / "runs").glob("*/*.mcap"))[-1]  # the one the last transit report is in
    info = subprocess.run(_cli("logs", "info", str(mcap)), cwd=REPO, capture_output=True, text=True, timeout=60,
                          env={**os.environ, "COLUMNS": "200"})  # fmt: skip
    assert f"across hosts: {transit.lost_count} message(s) lost in transit" in info.stdout, info.stdout[-2000:]
    assert "brain" in info.stdout and "cell" in info.stdout
    assert {s.sample_id: s for s in rows if s.sample_id in logged} == logged
