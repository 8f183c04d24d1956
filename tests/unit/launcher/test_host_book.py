"""The launcher's book of other hosts: who may join, what their reports say, when a host is lost and back."""

from __future__ import annotations

import pytest

from lab_config import LabConfigError, parse_lab_config
from lab_config.hosts_block import lab_file_digest
from protocols.messages import HostReport, JoinRequest, ServiceStatus
from services.launcher.host_book import HostBook

RAW = {
    "lab": {"lab_id": "t"},
    "hosts": {"cell": {"hub_endpoint": "tls/10.0.0.1:7448"}, "brain": {"hub_endpoint": "tls/10.0.0.1:7448"}},
    "services": {
        "recorder": {},
        "sim": {"host": "cell"},
        "robot": {"host": "cell"},
        "explorer": {"host": "brain"},
    },
}
DIGEST = lab_file_digest("the lab file")


def _book() -> HostBook:
    return HostBook(parse_lab_config(RAW, source="t.toml", digest=DIGEST), "t-1")


def _join(host="cell", digest=DIGEST, services=("sim", "robot"), pid=100) -> JoinRequest:
    return JoinRequest(host=host, lab_digest=digest, agent_pid=pid, services=services)


def _report(state="running", pid=100, seq=0) -> HostReport:
    statuses = tuple(ServiceStatus(service=s, state=state, restarts=0, host="cell") for s in ("sim", "robot"))
    return HostReport(host="cell", agent_pid=pid, seq=seq, statuses=statuses)


def test_placement_is_read_from_the_file_and_a_service_on_an_unknown_host_is_refused():
    lab = parse_lab_config(RAW, source="t.toml")
    assert lab.services_on("cell") == ["sim", "robot"] and lab.services_on("local") == ["recorder"]
    bad = {**RAW, "services": {"sim": {"host": "kitchen"}}}
    with pytest.raises(LabConfigError, match=r"services.sim.host: no host 'kitchen' \(hosts: local, cell, brain\)"):
        parse_lab_config(bad, source="t.toml")
    with pytest.raises(LabConfigError, match=r"hosts\.local: is the launcher's own machine"):
        parse_lab_config({**RAW, "hosts": {"local": {"hub_endpoint": "tcp/127.0.0.1:7447"}}}, source="t.toml")
    with pytest.raises(LabConfigError, match=r"hosts\.cell\.hub_endpoint"):
        parse_lab_config({**RAW, "hosts": {"cell": {"hub_endpoint": "10.0.0.1"}}}, source="t.toml")


def test_a_digest_ignores_windows_line_endings_and_nothing_else():
    assert lab_file_digest("a\r\nb\n") == lab_file_digest("a\nb\n") != lab_file_digest("a\nb \n")


@pytest.mark.parametrize(
    ("request_", "owner", "reason"),
    [
        (_join(digest=lab_file_digest("another file")), "host-cell", "its lab file differs from the hub's"),
        (_join(), "host-brain", "a host agent may start only the services placed on its own host"),
        (_join(host="kitchen", services=()), "host-kitchen", "the lab file has no host 'kitchen'"),
        (_join(services=("sim", "robot", "explorer")), "host-cell", "the lab file places sim, robot on it"),
    ],
)
def test_a_join_is_refused_naming_why(request_, owner, reason):
    reply, line = _book().judge(request_, owner, 0.0)
    assert not reply.accepted and reason in reply.reason and reason in line


def test_a_joined_host_is_lost_when_its_reports_stop_and_back_when_they_resume():
    book = _book()
    reply, line = book.judge(_join(), "host-cell", 0.0)
    assert reply.accepted and reply.services == ("sim", "robot") and "host cell joined" in line
    assert book.judge(_join(), "host-cell", 0.5)[1] == ""  # the same agent asking again: no new line
    assert book.statuses(0.0)["explorer"].detail == "waiting for host brain to join"
    assert book.state_of("sim") == "pending" and book.state_of("explorer") is None
    lines = book.report(_report(), "host-cell", 1.0)
    assert lines == ["sim on cell: pending -> running ()", "robot on cell: pending -> running ()"]
    assert book.state_of("sim") == "running"
    assert book.check(2.9, timeout_s=2.0) == []
    (lost,) = book.check(3.5, timeout_s=2.0)
    assert "host cell lost" in lost and "sim, robot unreachable" in lost
    assert book.check(4.0, timeout_s=2.0) == []  # said once
    assert book.state_of("sim") == "unreachable" and book.statuses(4.0)["robot"].state == "unreachable"
    (back,) = book.report(_report(seq=1), "host-cell", 13.0)
    assert back.startswith("host cell back after 10.0 s")
    assert book.state_of("robot") == "running" and book.losses()["cell"] == (1, 10.0)
    book.check(20.0, timeout_s=2.0)  # lost again at 15 s; a new agent joins at 25 s: the losses stay the host's
    book.judge(_join(pid=101), "host-cell", 25.0)
    assert book.losses()["cell"] == (2, 20.0)


def test_reports_from_another_key_or_an_old_agent_change_nothing():
    book = _book()
    book.judge(_join(), "host-cell", 0.0)
    assert "ignored a report naming host cell on the key of host-brain" in book.report(_report(), "host-brain", 1)[0]
    assert book.report(_report(pid=99), "host-cell", 1.0) == []
    assert book.state_of("sim") == "pending"
    reply, line = book.judge(_join(pid=101), "host-cell", 2.0)
    assert reply.accepted and "its agent restarted: was pid 100" in line
    assert not book.all_stopped("cell")
    book.report(_report("stopped", pid=101), "host-cell", 3.0)
    assert book.all_stopped("cell")
