"""The hub's access control with a real lab (`pushlab up`: the hub router child, sim, robot, camera as processes):
a viewer sees the lab but its query on `robot/execute_push` is refused and nothing moves (seen from the robot's
side), and the arm state it spoofs never reaches a subscriber; an operator's push works, a missing or wrong login
cannot connect, no service listens where a rogue peer could reach it, and a remote viewer logs in over TLS with an
exported credential."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import psutil
import pytest

from lab_config import LabConfig, load_lab_config
from protocols import codec, keys, topics
from protocols.bus import Bus, BusEndpoints, BusError, QueryRefused
from protocols.messages import ArmState, HubStatus, LocalizeRequest, PushRequest, ServiceStatus
from services.explorer.push_sampler import draw_push
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE, VIEWER_ROLE, local_credential
from services.runtime.service_processes import free_port, lab_file_text, sim_sections
from tests.helpers import PYTHON, REPO, wait_for

ADDRESS = "127.0.0.61"  # the sim's RTDE server
#: the stamp of an arm state a test spoofs (the robot's own are stamped with the time): seen only if let through
SPOOF_STAMP_NS = 1
REMOTE = "127.0.0.62"  # the hub's TLS endpoint for "another machine"
SERVICES = ("sim", "robot", "camera")


@dataclass
class Watched:
    """What a session hears of the lab."""

    keys: set[str] = field(default_factory=set)
    statuses: dict[str, ServiceStatus] = field(default_factory=dict)
    hub: HubStatus | None = None
    push_requests: int = 0
    tcp: list[tuple[float, float, float]] = field(default_factory=list)
    spoofed: int = 0  # arm states stamped SPOOF_STAMP_NS: a put the hub should have refused
    lock: threading.Lock = field(default_factory=threading.Lock)

    def attach(self, bus: Bus) -> None:
        bus.subscribe_raw(keys.lab_pattern(bus.lab_id), self._raw)

    def _raw(self, key: str, payload: bytes) -> None:
        with self.lock:
            self.keys.add(key)
        if key.endswith("/launcher/service_status"):
            status = codec.decode(ServiceStatus, payload)
            with self.lock:
                self.statuses[status.service] = status
        elif key.endswith("/launcher/hub_status"):
            self.hub = codec.decode(HubStatus, payload)
        elif key.endswith("/robot/execute_push/request"):
            with self.lock:
                self.push_requests += 1
        elif key.endswith("/robot/arm_state"):
            state = codec.decode(ArmState, payload)
            p = state.tcp_pose
            with self.lock:
                if state.stamp_ns == SPOOF_STAMP_NS:
                    self.spoofed += 1
                else:
                    self.tcp.append((p.x_m, p.y_m, p.z_m))

    def running(self) -> bool:
        with self.lock:
            return all(s in self.statuses and self.statuses[s].state == "running" for s in SERVICES)

    def last_tcp(self) -> np.ndarray:
        with self.lock:
            return np.array(self.tcp[-1])


@dataclass
class RunningLab:
    lab: LabConfig
    config: Path
    remote_endpoint: str
    operator: Bus
    watched: Watched
    launcher: subprocess.Popen[str]


@pytest.fixture(scope="module")
def running_lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningLab]:
    folder = tmp_path_factory.mktemp("acl")
    remote = f"tls/{REMOTE}:{free_port()}"
    sections = sim_sections(ADDRESS, 1.0) + f'[services.robot]\narm_host = "{ADDRESS}"\n[services.camera]\n'
    text = lab_file_text(folder, "acltest", sections).replace(
        "[bus]\n", f'[bus]\nremote_listen_endpoint = "{remote}"\n'
    )
    config = folder / "lab.toml"
    config.write_text(text)
    lab = load_lab_config(config)
    launcher = subprocess.Popen(
        [PYTHON, "-m", "services.tools.cli", "up", str(config), "--quiet"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    operator = lab_client(lab, "acl_test", OPERATOR_ROLE)
    try:
        operator.open(retry_for_s=60)
        watched = Watched()
        watched.attach(operator)
        wait_for(watched.running, 120, "sim, robot and camera running")
        wait_for(lambda: watched.tcp, 20, "the robot's arm state")
        yield RunningLab(lab, config, remote, operator, watched, launcher)
    finally:
        operator.close()
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(60)
        except subprocess.TimeoutExpired:
            launcher.kill()


def _spoofed_arm_state() -> bytes:
    """A valid arm state as the robot would publish it, stamped SPOOF_STAMP_NS."""
    from protocols.message_examples import EXAMPLES

    example = EXAMPLES[ArmState]
    return codec.encode(example.model_copy(update={"stamp_ns": SPOOF_STAMP_NS}))


def test_a_viewer_sees_the_lab_but_its_query_moves_nothing_and_its_puts_reach_no_one(running_lab: RunningLab) -> None:
    lab, watched = running_lab.lab, running_lab.watched
    requests_before, tcp_before = watched.push_requests, watched.last_tcp()
    seen = Watched()
    arm_key = topics.ARM_STATE.key(lab.lab.lab_id)
    with lab_client(lab, "monitor", VIEWER_ROLE).open() as viewer:
        seen.attach(viewer)
        wait_for(lambda: {"sim", "robot", "camera"} <= {k.split("/")[2] for k in set(seen.keys)}, 10, "the lab")
        wait_for(lambda: any(k.endswith("/robot/arm_state") for k in set(seen.keys)), 10, "the arm's state")
        request = _push_request(running_lab)
        for _ in range(3):  # a viewer publishes nothing: the robot's stream, spoofed, must reach no subscriber
            viewer.put_raw(arm_key, _spoofed_arm_state())
        with pytest.raises(QueryRefused, match="denied or no queryable: pushlab/acltest/robot/execute_push"):
            viewer.query(topics.EXECUTE_PUSH, request, timeout_s=10)
        # a read-only queryable is the viewer's to call
        assert viewer.query(topics.LOCALIZE, LocalizeRequest(settle_timeout_s=5), timeout_s=20).settled
    push_key = topics.EXECUTE_PUSH.key(lab.lab.lab_id)

    def refused(key: str) -> dict[str, int]:
        hub = watched.hub
        return {d.operation: d.count for d in hub.denied if d.role == VIEWER_ROLE and d.key == key} if hub else {}

    # the hub refused at its door and counted it, per role and key (with the control off: no count, a timeout)
    wait_for(lambda: refused(arm_key).get("Put", 0) >= 3, 10, "the hub's count of the viewer's puts")
    wait_for(lambda: refused(push_key).get("Query", 0) >= 1, 10, "the hub's count of the viewer's query")
    assert watched.hub is not None and watched.hub.access_control
    # nothing reached the robot or another session's subscriber (the viewer's own session hears its own puts
    # without the hub): 20 more of the robot's own arm states, none spoofed, the arm still
    heard = len(watched.tcp)
    wait_for(lambda: len(watched.tcp) >= heard + 20, 10, "20 more arm states from the robot")
    assert watched.spoofed == 0
    assert watched.push_requests == requests_before
    assert np.linalg.norm(watched.last_tcp() - tcp_before) < 1e-3
    combined = next(Path(lab.lab.runs_dir).glob("*/logs/combined.log")).read_text()
    assert f"denied: viewer Put on {arm_key}" in combined


def test_an_operator_push_works(running_lab: RunningLab) -> None:
    watched, operator = running_lab.watched, running_lab.operator
    requests_before, tcp_before = watched.push_requests, watched.last_tcp()
    moved = []
    threading.Thread(
        target=lambda: moved.append(wait_for(lambda: np.linalg.norm(watched.last_tcp() - tcp_before) > 0.01, 60, "")),
        daemon=True,
    ).start()
    result = operator.query(topics.EXECUTE_PUSH, _push_request(running_lab), timeout_s=120)
    assert result.ok, result.reason
    assert moved, "the arm never moved"
    wait_for(lambda: watched.push_requests == requests_before + 1, 10, "the served request on its log stream")


def test_no_login_or_a_wrong_one_cannot_connect(running_lab: RunningLab) -> None:
    lab = running_lab.lab
    hub = (lab.bus.hub_endpoint,)
    with pytest.raises(BusError, match="without a login"):
        Bus(lab.lab.lab_id, "rogue", BusEndpoints(connect=hub, mode="client")).open()
    with pytest.raises(BusError, match="logged in as 'viewer'"):
        Bus(lab.lab.lab_id, "rogue", BusEndpoints(connect=hub, mode="client", login=("viewer", "guess"))).open()
    operator = local_credential(lab, OPERATOR_ROLE)
    with pytest.raises(BusError, match="logged in as 'admin'"):
        Bus(
            lab.lab.lab_id, "rogue", BusEndpoints(connect=hub, mode="client", login=("admin", operator.password))
        ).open()


def test_no_service_listens_so_a_rogue_peer_can_only_reach_the_hub(running_lab: RunningLab) -> None:
    lab, watched = running_lab.lab, running_lab.watched
    hub_port = int(lab.bus.hub_endpoint.rsplit(":", 1)[1])
    rtde_ports = {30001, 30002, 30003, 30004, 29999}  # the sim's UR controller ports, on its own address
    for name in SERVICES:
        pid = watched.statuses[name].pid
        assert pid is not None
        listening = [c.laddr for c in psutil.Process(pid).net_connections("tcp") if c.status == psutil.CONN_LISTEN]
        allowed = [a for a in listening if name == "sim" and a.ip == ADDRESS and a.port in rtde_ports]
        assert listening == allowed, f"{name} listens on {listening}"
        assert all(a.port != hub_port for a in listening)
    # a peer without a login opens (Zenoh peers retry quietly) but gets no link to the hub, so its put goes nowhere
    rogue = Bus(lab.lab.lab_id, "rogue", BusEndpoints(connect=(lab.bus.hub_endpoint,), mode="peer")).open()
    try:
        assert not rogue.wait_connected(2.0)
        rogue.put_raw(topics.ARM_STATE.key(lab.lab.lab_id), _spoofed_arm_state())
        heard = len(watched.tcp)
        wait_for(lambda: len(watched.tcp) >= heard + 20, 10, "20 more arm states from the robot")
    finally:
        rogue.close()
    assert watched.spoofed == 0


def test_a_remote_viewer_logs_in_over_tls_with_an_exported_credential(running_lab: RunningLab, tmp_path: Path) -> None:
    credential = tmp_path / "viewer.json"
    keys_out = _cli("keys", "--config", str(running_lab.config), "--export", VIEWER_ROLE, str(credential))
    assert keys_out.returncode == 0, keys_out.stdout + keys_out.stderr
    assert credential.stat().st_mode & 0o777 == 0o600
    assert json.loads(credential.read_text())["ca_pem"].startswith("-----BEGIN CERTIFICATE-----")
    # "another machine": no lab file of this lab (the embedded default), the lab id and the exported credential
    monitor = ("monitor", "--connect", running_lab.remote_endpoint, "--lab-id", "acltest", "--role", VIEWER_ROLE)
    out = _cli(*monitor, "--credentials", str(credential), "--once", "--duration-s", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "robot/arm_state" in out.stdout and "camera" in out.stdout
    # a credential signed by another CA (another lab's secrets) is refused by the TLS handshake
    other = tmp_path / "other"
    other.mkdir()
    other_cfg = other / "lab.toml"
    other_cfg.write_text(lab_file_text(other, "acltest", ""))
    rogue = tmp_path / "rogue.json"
    assert _cli("keys", "--config", str(other_cfg), "--export", VIEWER_ROLE, str(rogue)).returncode == 0
    refused = _cli(*monitor, "--credentials", str(rogue), "--once", "--duration-s", "1", cwd=tmp_path)
    assert refused.returncode != 0
    assert "cannot open a client bus session" in refused.stdout + refused.stderr


def _cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [PYTHON, "-m", "services.tools.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=120,
        env={**os.environ, "COLUMNS": "200", "PYTHONPATH": str(REPO)},
    )  # fmt: skip


def _push_request(running: RunningLab) -> PushRequest:
    """A push the explorer would make from where the camera sees the box now (asked as the operator)."""
    lab = running.lab
    pose = running.operator.query(topics.LOCALIZE, LocalizeRequest(settle_timeout_s=5), timeout_s=20).pose
    zoned = draw_push(np.random.default_rng(7), lab.cell.box.footprint, 2, lab.cell.zones, pose, 50)
    assert zoned is not None, "the box is in the emergency zone"
    return PushRequest(request_id=f"acl-{time.monotonic_ns()}", object_pose=pose, push=zoned.push, snapshots=False)


def test_a_killed_hub_is_started_again_and_the_lab_goes_on_guarded(running_lab: RunningLab) -> None:
    """Last in this module: SIGKILL of the hub. The launcher starts it again, every client reconnects, no service
    is restarted for the gap, and the new hub refuses a viewer's push as the first did."""
    lab, watched = running_lab.lab, running_lab.watched
    hub = watched.hub
    assert hub is not None and hub.pid is not None and hub.restarts == 0
    pids = {name: watched.statuses[name].pid for name in SERVICES}
    os.kill(hub.pid, signal.SIGKILL)
    wait_for(lambda: watched.hub is not None and watched.hub.restarts == 1 and watched.hub.running, 30, "a new hub")
    assert watched.hub is not None and watched.hub.pid != hub.pid
    heard = len(watched.tcp)
    wait_for(lambda: len(watched.tcp) > heard + 10, 20, "arm states through the new hub")
    assert {name: watched.statuses[name].pid for name in SERVICES} == pids
    assert all(watched.statuses[name].restarts == 0 for name in SERVICES)
    with lab_client(lab, "monitor", VIEWER_ROLE).open() as viewer, pytest.raises(QueryRefused):
        viewer.query(topics.EXECUTE_PUSH, _push_request(running_lab), timeout_s=10)
