"""The launcher with real service processes on loopback: start in order, restart after SIGKILL, stop cleanly,
and a session MCAP that holds every message that was published."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import psutil

from lab_config import load_lab_config
from protocols import topics
from protocols.bus import Bus, BusEndpoints
from protocols.mcap_log import ReadReport, read_bus_messages
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE, ensure_lab_secrets
from services.runtime.lab_watch import ServiceStatusWatch
from services.runtime.python_process import start_python
from services.runtime.service_processes import free_port
from tests.helpers import PYTHON, REPO, wait_for, write_lab_config


class BeatLog:
    """Every heartbeat heard, with when; the statuses through the lab's one status watch."""

    def __init__(self):
        self.lock = threading.Lock()
        self.beats = []  # (monotonic, service, pid, state)
        self.watch: ServiceStatusWatch | None = None

    def on_beat(self, beat, key):
        with self.lock:
            self.beats.append((time.monotonic(), beat.service, beat.pid, beat.state))

    def status(self, service):
        assert self.watch is not None, "not listening"
        return self.watch.status(service)

    def pids(self, service, state="ok"):
        with self.lock:
            return [p for _, s, p, st in self.beats if s == service and st == state]

    def first_beat_after(self, service, t0, not_pid):
        with self.lock:
            return next((t for t, s, p, _ in self.beats if s == service and t >= t0 and p != not_pid), None)


def _client(lab) -> Bus:
    """A read-only test client of the lab's hub, waiting for the launcher to open it."""
    bus = lab_client(lab, "testclient", OPERATOR_ROLE)
    return bus.open(retry_for_s=30.0)


@contextlib.contextmanager
def _listening(lab, log: BeatLog) -> Iterator[Bus]:
    """A test client of the lab's hub feeding `log` with heartbeats and service statuses."""
    with _client(lab) as bus:
        bus.subscribe(topics.HEARTBEAT, log.on_beat)
        log.watch = ServiceStatusWatch(bus)
        yield bus


def _start_launcher(cfg: Path) -> subprocess.Popen:
    return start_python("services.tools.cli", "up", str(cfg), "--quiet", cwd=REPO, stdout=subprocess.PIPE, text=True)


def _session_processes(session_marker: str) -> list[int]:
    found = []
    for proc in psutil.process_iter(["pid", "cmdline"]):
        try:
            if session_marker in (proc.environ().get("PUSHLAB_SESSION_DIR") or ""):
                found.append(proc.pid)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_sigkilled_service_is_started_again_within_3_s_ctrl_c_leaves_no_child_and_the_mcap_holds_everything(lab_dir):
    cfg = write_lab_config(
        lab_dir,
        """
[services.recorder]
flush_period_s = 0.2

[services.ticker]
module = "tests.fixtures.ticker_service"
burst_count = 40
""",
    )
    lab = load_lab_config(cfg)
    log = BeatLog()
    launcher = _start_launcher(cfg)
    try:
        with _listening(lab, log):
            wait_for(lambda: log.pids("ticker"), 60, "the ticker to be ready")
            recorder_pid = log.pids("recorder")[0]
            first_pid = log.pids("ticker")[0]
            # started in order: the recorder said it was ready before the ticker existed
            assert min(t for t, s, p, st in log.beats if s == "recorder" and st == "ok") < min(
                t for t, s, _, _ in log.beats if s == "ticker"
            )

            killed_at, killed_wall_s = time.monotonic(), time.time()
            os.kill(first_pid, signal.SIGKILL)
            wait_for(lambda: log.first_beat_after("ticker", killed_at, first_pid), 30, "the restarted ticker's beat")
            second_pid = wait_for(lambda: [p for p in log.pids("ticker") if p != first_pid], 10, "ticker ready")[0]
            # the launcher's part, whatever the machine's load does to a Python start: it saw the exit and started
            # the new process within 3 s of the kill (its back-off is 0.1 s)
            restarted_s = psutil.Process(second_pid).create_time() - killed_wall_s
            assert restarted_s <= 3.0, f"the ticker was started again {restarted_s:.2f} s after the kill"
            wait_for(
                lambda: (
                    log.status("ticker")
                    and log.status("ticker").restarts == 1
                    and log.status("ticker").state == "running"
                ),
                5,
                "service_status to show the restart",
            )
    finally:
        launcher.send_signal(signal.SIGINT)  # what Ctrl-C in the launcher's terminal sends
        out, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 0, out
    sessions = list((lab_dir / "runs").iterdir())
    assert len(sessions) == 1
    session = sessions[0]
    for pid in (recorder_pid, first_pid, second_pid):
        assert not psutil.pid_exists(pid), f"pid {pid} still exists after Ctrl-C"
    assert _session_processes(str(session)) == []

    sent = sum(int(p.read_text()) for p in session.glob("ticker-sent-*.txt"))
    assert sent == 80  # two ticker lives, 40 events each
    logs = sorted(session.glob("*.mcap"))
    assert len(logs) == 1
    messages = list(read_bus_messages(logs[0]))
    events = [m for m in messages if m.key == topics.EVENT.key(lab.lab.lab_id, "ticker")]
    assert len(events) == sent
    assert all(m.role == "message" for m in messages)
    statuses = [m for m in messages if m.key == topics.SERVICE_STATUS.key(lab.lab.lab_id)]
    assert statuses, "the launcher's service_status stream is in the session log"
    assert (session / "logs" / "ticker.log").read_text().count("ticker: got SIGTERM") == 1
    stopping = [line for line in (session / "logs" / "combined.log").read_text().splitlines() if "got SIGTERM" in line]
    assert [("ticker" in line, "recorder" in line) for line in stopping] == [(True, False), (False, True)], (
        "stopped in reverse start order: the ticker, then the recorder"
    )
    combined = (session / "logs" / "combined.log").read_text()
    assert "-> restarting (exited with SIGKILL; restart in" in combined and "recorder" in combined


def test_a_hung_service_is_killed_and_restarted_and_a_sigkilled_launcher_takes_its_children(lab_dir):
    cfg = write_lab_config(
        lab_dir,
        """
[services.recorder]
flush_period_s = 0.2

[services.ticker]
module = "tests.fixtures.ticker_service"
burst_count = 3
hang_on_first_start = true
heartbeat_period_s = 0.2
""",
    )
    lab = load_lab_config(cfg)
    log = BeatLog()
    launcher = _start_launcher(cfg)
    try:
        with _listening(lab, log):
            first_pid = wait_for(lambda: log.pids("ticker"), 60, "the ticker to be ready")[0]
            session = next((lab_dir / "runs").iterdir())
            wait_for(lambda: (session / "ticker-hung-once").exists(), 10, "the ticker to freeze")
            second_pid = wait_for(lambda: [p for p in log.pids("ticker") if p != first_pid], 20, "a new ticker")[0]
            assert not psutil.pid_exists(first_pid) or psutil.Process(first_pid).status() == psutil.STATUS_ZOMBIE
            wait_for(lambda: log.status("ticker").restarts == 1, 5, "the status to count the restart")
            children = _session_processes(str(session))
            assert set(children) >= {second_pid, log.pids("recorder")[0]}
            launcher.kill()  # SIGKILL: no chance to stop anything itself
            launcher.wait(10)
            wait_for(lambda: not _session_processes(str(session)), 15, "the launcher's children to end with it")
            # exiting processes drop out of that list a moment before they are gone: wait for the pids themselves
            wait_for(lambda: not any(_alive(p) for p in children), 15, "every child to have exited")
    finally:
        if launcher.poll() is None:
            launcher.kill()
        launcher.communicate(timeout=30)
    combined = (session / "logs" / "combined.log").read_text()
    assert "killed as hung" in combined, combined[-2000:]
    (mcap,) = session.glob("*.mcap")
    report = ReadReport()
    messages = list(read_bus_messages(mcap, report))
    assert any(m.key.endswith("/ticker/heartbeat") for m in messages)
    assert report.recovery.finished, "the recorder got SIGTERM from the kernel and finished its file"


def test_a_service_that_keeps_dying_is_given_up_on_and_the_lab_keeps_running(lab_dir):
    cfg = write_lab_config(
        lab_dir,
        """
[services.recorder]

[services.crasher]
module = "tests.fixtures.crashing_service"
""",
        launcher="restart_limit_count = 2",
    )
    lab = load_lab_config(cfg)
    log = BeatLog()
    launcher = _start_launcher(cfg)
    try:
        with _listening(lab, log):
            wait_for(
                lambda: log.status("crasher") and log.status("crasher").state == "failed",
                60,
                "the crasher to be given up on",
            )
            status = log.status("crasher")
            assert status.restarts == 2 and "restart limit 2 reached" in status.detail
            assert "code 3" in status.detail
            assert log.status("recorder").state == "running"
    finally:
        launcher.send_signal(signal.SIGTERM)
        out, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 1, out  # a service failed for good


def test_a_second_lab_on_the_same_hub_endpoint_is_a_clear_error(lab_dir):
    cfg = write_lab_config(lab_dir, "[services.recorder]\n")
    lab = load_lab_config(cfg)
    with Bus(lab.lab.lab_id, "other-lab", BusEndpoints(listen=(lab.bus.hub_endpoint,))):
        out = subprocess.run(
            [PYTHON, "-m", "services.tools.cli", "up", str(cfg), "--duration-s", "5"],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert out.returncode == 1
    text = out.stdout + out.stderr
    assert "Address already in use" in text and "another lab" in text and "Traceback" not in text


def test_a_damaged_hub_certificate_is_a_clear_error_and_starts_nothing(lab_dir):
    cfg = write_lab_config(lab_dir, "[services.recorder]\n")
    cfg.write_text(
        cfg.read_text().replace("[bus]\n", f'[bus]\nremote_listen_endpoint = "tls/127.0.0.67:{free_port()}"\n')
    )
    lab = load_lab_config(cfg)
    folder = ensure_lab_secrets(lab)
    (folder / "hub.pem").write_text("-----BEGIN CERTIFICATE-----\nnot base64 at all\n")
    out = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "up", str(cfg), "--duration-s", "5"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "the hub did not start" in text and "TLS listener" in text and "Traceback" not in text
    assert not list((lab_dir / "runs").glob("*/*.mcap")), "no service was started"
