"""Three test hosts as network namespaces on one bridge (`services/tools/netns_hosts.py`): a Zenoh router in `ops`, a
client publishing in `cell`, a client subscribing in `brain`, each its own process inside its own host, talking
only over the bridge's 10.213.x.0/24 addresses. Then `brain`'s link goes down for 10 s and up again: nothing
passes while it is down, traffic flows again after it without a restart, and the test prints what of the
partition's messages arrived late and what was lost (Zenoh's best-effort puts: the multi-host lab's recorder
must count such losses). Skips, saying why, where namespaces cannot be made (not root, no iproute2)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.tools.netns_hosts import NetnsHosts, unavailable
from tests.helpers import wait_for

pytestmark = pytest.mark.integration
PARTITION_S = 10.0  # the partition

PEER = r"""
import json, sys, threading, time, zenoh
role, endpoint, out = sys.argv[1], sys.argv[2], sys.argv[3]
conf = zenoh.Config()
conf.insert_json5("mode", json.dumps("router" if role == "router" else "client"))
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints" if role == "router" else "connect/endpoints", json.dumps([endpoint]))
session = zenoh.open(conf)
log = open(out, "a", buffering=1)
log.write("ready\n")
if role == "subscriber":
    session.declare_subscriber("pltest/count", lambda s: log.write(s.payload.to_bytes().decode() + "\n"))
n = 0
while True:
    if role == "publisher":
        n += 1
        session.put("pltest/count", str(n))
        log.write(f"{n}\n")
    time.sleep(0.02)
"""


def _numbers(path: Path) -> list[int]:
    if not path.exists():
        return []
    return [int(v) for v in path.read_text().split() if v.isdigit()]


@pytest.fixture
def hosts() -> Iterator[NetnsHosts]:
    why = unavailable()
    if why is not None:
        pytest.skip(why)
    with NetnsHosts(("ops", "cell", "brain")) as made:
        yield made


def test_three_namespace_hosts_meet_over_a_router_and_a_partitioned_host_comes_back(
    hosts: NetnsHosts, tmp_path: Path
) -> None:
    script = tmp_path / "peer.py"
    script.write_text(PEER)
    endpoint = f"tcp/{hosts.address['ops']}:7447"
    logs = {role: tmp_path / f"{role}.log" for role in ("router", "publisher", "subscriber")}
    placed = {"router": "ops", "publisher": "cell", "subscriber": "brain"}
    procs = []
    try:
        for role in ("router", "subscriber", "publisher"):
            cmd = hosts.command(placed[role], [sys.executable, str(script), role, endpoint, str(logs[role])])
            procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
            wait_for(lambda r=role: logs[r].exists() and "ready" in logs[r].read_text(), 30, f"the {role} up")
        wait_for(lambda: len(_numbers(logs["subscriber"])) >= 20, 30, "20 messages from cell at brain via ops")

        hosts.link("brain", up=False)
        cut_at = time.monotonic()
        published_at_cut = max(_numbers(logs["publisher"]))
        received_at_cut = len(_numbers(logs["subscriber"]))
        wait_for(lambda: time.monotonic() - cut_at >= PARTITION_S, PARTITION_S + 5, "the partition's 10 s")
        received_in_partition = len(_numbers(logs["subscriber"])) - received_at_cut
        published_at_heal = max(_numbers(logs["publisher"]))
        hosts.link("brain", up=True)

        # traffic published after the link is back reaches brain, through the same processes (no restart)
        wait_for(lambda: max(_numbers(logs["subscriber"]), default=0) > published_at_heal, 60,
                 "a message published after the partition at brain")  # fmt: skip
        assert all(p.poll() is None for p in procs), "a peer exited"
        assert received_in_partition <= 5, f"{received_in_partition} messages crossed a link that was down"
        got = set(_numbers(logs["subscriber"]))
        during = range(published_at_cut + 1, published_at_heal + 1)
        late = sum(1 for n in during if n in got)
        print(f"partition {PARTITION_S:g} s: {len(during)} published by cell, {late} reached brain after the link "
              f"came back, {len(during) - late} lost (best-effort puts)")  # fmt: skip
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(timeout=10)
