"""A host agent on this machine (the same code that runs on another one): it joins the launcher's session, runs
the service placed on its host, and the launcher names the host in `service_status`; killed -9 its service ends
with it, the launcher reports the host lost within its heartbeat timeout, a new agent brings the service back;
agents with another lab file or another host's credentials are refused, the reason in both logs."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import psutil

from lab_config import load_lab_config
from protocols import codec, topics
from protocols.mcap_log import read_bus_messages
from protocols.messages import Heartbeat, HostReport, TransitReport
from protocols.messages.base import CLOCK_SKEW_ENV
from services.runtime.python_process import start_python
from tests.helpers import PYTHON, REPO, free_port, wait_for, write_lab_config
from tests.integration.test_launcher import BeatLog, _alive, _listening, _start_launcher

HOSTS = """
[hosts.cell]
hub_endpoint = "tcp/127.0.0.1:{port}"
clock_period_s = 1.0

[hosts.brain]
hub_endpoint = "tcp/127.0.0.1:{port}"
"""

SERVICES = """
[services.recorder]
flush_period_s = 0.2

[services.ticker]
module = "tests.fixtures.ticker_service"
host = "cell"
"""


def _agent(cfg: Path, host: str, credentials: Path | None = None, env: dict | None = None) -> subprocess.Popen:
    extra = ["--credentials", str(credentials)] if credentials else []
    return start_python(
        "services.tools.cli", "host", "join", "--config", str(cfg), "--host", host, *extra,
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env={**os.environ, **(env or {})},
    )  # fmt: skip


def _combined(lab_dir: Path) -> str:
    return "\n".join(p.read_text() for p in (lab_dir / "runs").glob("*/logs/combined.log"))


def _export(cfg: Path, host: str, out: Path) -> Path:
    subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "keys", "--config", str(cfg),
         "--export", f"host:{host}", str(out)],
        cwd=REPO, check=True, capture_output=True, timeout=60,
    )  # fmt: skip
    return out


def test_an_agent_runs_its_hosts_service_dies_with_it_and_a_new_agent_brings_it_back(lab_dir):
    port = free_port()
    cfg = write_lab_config(lab_dir, HOSTS.format(port=port) + SERVICES, port=port)
    lab = load_lab_config(cfg)
    bundle = _export(cfg, "cell", lab_dir / "cell.json")
    log = BeatLog()
    launcher = _start_launcher(cfg)
    agents: list[subprocess.Popen] = []
    try:
        with _listening(lab, log):
            wait_for(lambda: log.status("ticker") and log.status("ticker").detail.startswith("waiting for host"),
                     60, "the launcher to wait for host cell")  # fmt: skip
            agents.append(_agent(cfg, "cell", bundle))
            wait_for(lambda: log.pids("ticker"), 60, "the ticker, started by the cell agent")
            first = log.pids("ticker")[0]
            assert psutil.Process(first).parent().pid == agents[0].pid  # the agent's child, not the launcher's
            wait_for(lambda: log.status("ticker").state == "running", 10, "service_status: ticker running")
            assert log.status("ticker").host == "cell" and log.status("recorder").host == "local"

            killed = time.monotonic()
            agents[0].send_signal(signal.SIGKILL)
            agents[0].wait(timeout=10)
            wait_for(lambda: not _alive(first), 10, "the ticker to end with its agent")
            wait_for(lambda: log.status("ticker").state == "unreachable", 10, "the launcher to mark ticker unreachable")
            lost_after = time.monotonic() - killed
            # the launcher's heartbeat timeout (2 s) plus a status period and a poll
            assert lost_after <= lab.launcher.heartbeat_timeout_s + 1.5, lost_after
            assert "host cell lost: no report from its agent" in _combined(lab_dir)

            agents.append(_agent(cfg, "cell", bundle))
            wait_for(lambda: [p for p in log.pids("ticker") if p != first], 60, "a new ticker from the new agent")
            wait_for(lambda: log.status("ticker").state == "running", 10, "service_status: ticker running again")
            assert "its agent restarted" in _combined(lab_dir)
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=60)
        for agent in agents:
            if agent.poll() is None:
                agent.wait(timeout=30)
    assert launcher.returncode == 0, out
    agent_out = agents[-1].stdout.read() if agents[-1].stdout else ""
    assert agents[-1].returncode == 0, agent_out
    assert "the launcher stops the lab" in agent_out
    assert not _alive(next(p for p in log.pids("ticker") if p != first))


def test_agents_with_another_lab_file_or_another_hosts_credentials_are_refused_saying_why(lab_dir):
    port = free_port()
    cfg = write_lab_config(lab_dir, HOSTS.format(port=port) + SERVICES, port=port)
    other = lab_dir / "other.toml"
    other.write_text(cfg.read_text() + "\n# edited on the cell machine\n")
    cell_bundle = _export(cfg, "cell", lab_dir / "cell.json")
    launcher = _start_launcher(cfg)
    try:
        changed = _agent(other, "cell", cell_bundle)
        out, _ = changed.communicate(timeout=90)
        assert changed.returncode == 2, out
        assert "its lab file differs from the hub's" in out
        wait_for(lambda: "host cell (agent pid" in _combined(lab_dir), 10, "the refusal in the launcher's log")
        assert "its lab file differs from the hub's" in _combined(lab_dir)

        # cell's bundle logs in as host-cell; asking for brain's part is refused by the launcher
        impostor = _agent(cfg, "brain", cell_bundle)
        out, _ = impostor.communicate(timeout=90)
        assert impostor.returncode == 2, out
        assert "a host agent may start only the services placed on its own host" in out
        wait_for(lambda: "role host-cell asked to run host brain" in _combined(lab_dir), 10, "the launcher's log")
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=60)
    assert launcher.returncode == 0, out


SKEW_NS = 2_000_000_000  # the cell machine's clock 2 s ahead of the hub's


def test_a_host_2_s_ahead_is_measured_within_5_ms_and_the_log_puts_its_messages_when_they_happened(lab_dir):
    port = free_port()
    cfg = write_lab_config(lab_dir, HOSTS.format(port=port) + SERVICES, port=port)
    lab = load_lab_config(cfg)
    log = BeatLog()
    reports: list[HostReport] = []
    launcher = _start_launcher(cfg)
    agent = _agent(cfg, "cell", _export(cfg, "cell", lab_dir / "cell.json"), env={CLOCK_SKEW_ENV: str(SKEW_NS)})
    try:
        with _listening(lab, log) as bus:
            bus.subscribe(topics.HOST_REPORT, lambda report, key: reports.append(report))
            wait_for(lambda: log.status("ticker") and log.status("ticker").state == "running", 60, "the ticker")
            measured = wait_for(lambda: [r for r in reports if r.clock_offset_ns is not None], 10, "an offset")[-1]
            assert abs(measured.clock_offset_ns - SKEW_NS) <= 5e6, measured
            assert measured.clock_error_bound_ns is not None and measured.clock_error_bound_ns <= 5e6
            ticker_pid = log.pids("ticker")[0]
            wait_for(lambda: len(log.pids("ticker")) >= 6, 10, "a few ticker heartbeats")
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=60)
        agent.wait(timeout=30)
    assert launcher.returncode == 0, out
    beats, transit = [], None
    for path in sorted((lab_dir / "runs").glob("*/*.mcap")):
        for m in read_bus_messages(path):
            if m.key.endswith("/ticker/heartbeat"):
                beat = codec.decode(Heartbeat, m.payload)
                if beat.pid == ticker_pid:
                    beats.append((beat.stamp_ns, m.publish_time_ns, m.log_time_ns))
            elif m.key.endswith("/recorder/transit"):
                transit = codec.decode(TransitReport, m.payload)
    assert len(beats) >= 6
    for stamp_ns, happened_ns, logged_ns in beats:
        assert abs(stamp_ns - logged_ns - SKEW_NS) < 0.5e9  # its own stamp: 2 s ahead of the recorder's clock
        assert 0 <= logged_ns - happened_ns < 0.5e9  # corrected: it happened before it was logged, shortly
    assert [h for _, h, _ in beats] == sorted(h for _, h, _ in beats)
    assert transit is not None and [h.host for h in transit.hosts] == ["cell"]
    assert abs(transit.hosts[0].offset_ns - SKEW_NS) <= 5e6
    info = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "logs", "info", str(next((lab_dir / "runs").glob("*/*.mcap")))],
        cwd=REPO, capture_output=True, text=True, timeout=60, env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip
    shown = re.search(r"cell\s*\S\s*\+(\d+\.\d+)", info.stdout)  # the offset column, in ms
    assert "across hosts" in info.stdout and shown is not None, info.stdout
    assert abs(float(shown.group(1)) - SKEW_NS / 1e6) <= 5.0, shown.group(0)


def test_over_tls_a_host_needs_a_certificate_the_labs_ca_signed_not_only_its_passwords(lab_dir):
    port, tls_port = free_port(), free_port()
    hosts = f'[hosts.cell]\nhub_endpoint = "tls/127.0.0.1:{tls_port}"\njoin_timeout_s = 2.0\n'
    cfg = write_lab_config(lab_dir, hosts + SERVICES, port=port)
    cfg.write_text(cfg.read_text().replace("[bus]\n", f'[bus]\nremote_listen_endpoint = "tls/127.0.0.1:{tls_port}"\n'))
    bundle = json.loads(_export(cfg, "cell", lab_dir / "cell.json").read_text())
    other_dir = lab_dir / "other"
    other_dir.mkdir()
    other = write_lab_config(other_dir, hosts + SERVICES, port=free_port())
    stranger = json.loads(_export(other, "cell", other_dir / "cell.json").read_text())
    forged = lab_dir / "forged.json"  # cell's passwords, a certificate of another lab's CA
    forged.write_text(json.dumps(bundle | {"cert_pem": stranger["cert_pem"], "key_pem": stranger["key_pem"]}))
    bare = lab_dir / "bare.json"  # cell's passwords and no certificate
    bare.write_text(json.dumps(bundle | {"cert_pem": "", "key_pem": ""}))
    lab = load_lab_config(cfg)
    log = BeatLog()
    launcher = _start_launcher(cfg)
    try:
        with _listening(lab, log):
            for credentials in (forged, bare):
                refused = _agent(cfg, "cell", credentials)
                out, _ = refused.communicate(timeout=60)
                assert refused.returncode == 3 and "cannot reach the hub" in out, out
            assert "host cell" not in _combined(lab_dir)  # it never got as far as a join
            reasons = _combined(lab_dir)
            not_ours = "invalid peer certificate: BadSignature: its certificate was not signed by this lab's CA"
            assert f"refused a TLS client: {not_ours}" in reasons
            assert "refused a TLS client: peer sent no certificates: it presented no client certificate" in reasons
            good = _agent(cfg, "cell", lab_dir / "cell.json")
            wait_for(lambda: log.status("ticker") and log.status("ticker").state == "running", 60, "the ticker")
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=60)
    assert launcher.returncode == 0, out
    assert good.wait(timeout=30) == 0


def test_a_launcher_killed_9_leaves_the_agent_waiting_then_stopping_its_services_without_orphans(lab_dir):
    port = free_port()
    patience = "clock_period_s = 1.0\nlauncher_lost_timeout_s = 4.0"
    hosts = HOSTS.format(port=port).replace("clock_period_s = 1.0", patience)
    cfg = write_lab_config(lab_dir, hosts + SERVICES, port=port)
    lab = load_lab_config(cfg)
    log = BeatLog()
    launcher = _start_launcher(cfg)
    agent = _agent(cfg, "cell", _export(cfg, "cell", lab_dir / "cell.json"))
    try:
        with _listening(lab, log):
            wait_for(lambda: log.status("ticker") and log.status("ticker").state == "running", 60, "the ticker")
            ticker = log.pids("ticker")[0]
        launcher.send_signal(signal.SIGKILL)
        launcher.wait(timeout=10)
        out, _ = agent.communicate(timeout=60)  # it waits launcher_lost_timeout_s, then gives up
    finally:
        for proc in (launcher, agent):
            if proc.poll() is None:
                proc.kill()
    assert agent.returncode == 3, out
    assert "lost the launcher" in out and "giving up" in out and "its services stopped" in out
    wait_for(lambda: not _alive(ticker), 10, "the ticker to be stopped with the agent")
