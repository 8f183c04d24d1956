"""Hosts as Linux network namespaces on this machine (the multi-host tests, `pushlab bench hosts`): one bridge,
one namespace per host joined to it by a veth pair, addresses of the caller's own choosing inside the namespaces
(10.213.<n>.<i>/24, never on the machine's own interfaces). A host's link can be taken down and up (a
partition), and commands run inside a host (`ip netns exec`). Needs root (CAP_NET_ADMIN) and iproute2:
`unavailable()` says why not, so a test can skip and a bench can say so.

Names carry a tag from the process id, so parallel test workers and a crashed earlier run do not collide;
`close()` removes everything it made (deleting a namespace deletes its veth ends, and with them the pairs)."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field

IP_TIMEOUT_S = 10.0


def _ip(*args: str, netns: str | None = None) -> None:
    cmd = ["ip", *(("netns", "exec", netns, "ip") if netns else ()), *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=IP_TIMEOUT_S, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {done.stderr.strip() or done.returncode}")


def unavailable() -> str | None:
    """Why namespace hosts cannot be made here (not root, no `ip`, no permission), or None."""
    if shutil.which("ip") is None:
        return "network-namespace hosts need iproute2's `ip`, which this machine lacks"
    if os.geteuid() != 0:
        return "network-namespace hosts need root (CAP_NET_ADMIN); this test runs as another user"
    probe = f"plprobe{os.getpid() % 100000}"
    try:
        _ip("netns", "add", probe)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        return f"network namespaces cannot be made here: {exc}"
    _ip("netns", "del", probe)
    return None


_SETS = itertools.count()


@dataclass
class NetnsHosts:
    """Hosts `names` on one bridge; `address[name]` is each one's, `namespace[name]` its namespace."""

    names: Sequence[str]
    subnet: int = field(default_factory=lambda: 1 + os.getpid() % 250)
    #: names this set's links and namespaces: the process and a count of its sets (a set made right after another
    #: must not meet the links the kernel is still tearing down)
    tag: str = field(default_factory=lambda: f"{os.getpid() % 10000:04d}{next(_SETS) % 100:02d}")
    address: dict[str, str] = field(default_factory=dict)
    namespace: dict[str, str] = field(default_factory=dict)
    _ports: dict[str, str] = field(default_factory=dict)  # the bridge side of each host's veth pair

    @property
    def bridge(self) -> str:
        return f"plbr{self.tag}"

    def open(self) -> NetnsHosts:
        try:
            _ip("link", "add", self.bridge, "type", "bridge")
            _ip("link", "set", self.bridge, "up")
            for i, name in enumerate(self.names, start=1):
                ns, port = f"pl{self.tag}-{name}", f"plv{self.tag}{i}"
                _ip("netns", "add", ns)
                self.namespace[name] = ns
                _ip("link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
                self._ports[name] = port
                _ip("link", "set", port, "master", self.bridge)
                _ip("link", "set", port, "up")
                self.address[name] = f"10.213.{self.subnet}.{i}"
                _ip("addr", "add", f"{self.address[name]}/24", "dev", "eth0", netns=ns)
                _ip("link", "set", "eth0", "up", netns=ns)
                _ip("link", "set", "lo", "up", netns=ns)
        except BaseException:
            self.close()
            raise
        return self

    def link(self, name: str, up: bool) -> None:
        """Take host `name`'s link to the bridge down (a partition: its peer loses carrier) or up again."""
        _ip("link", "set", self._ports[name], "up" if up else "down")

    def command(self, name: str, argv: Sequence[str]) -> list[str]:
        """`argv` run inside host `name`'s namespace."""
        return ["ip", "netns", "exec", self.namespace[name], *argv]

    def close(self) -> None:
        # the bridge's ends first: deleting one deletes its pair at once, where a deleted namespace's links go
        # with it only when the kernel gets round to it
        for port in self._ports.values():
            subprocess.run(["ip", "link", "del", port], capture_output=True, timeout=IP_TIMEOUT_S, check=False)
        for ns in self.namespace.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=IP_TIMEOUT_S, check=False)
        subprocess.run(["ip", "link", "del", self.bridge], capture_output=True, timeout=IP_TIMEOUT_S, check=False)
        self.namespace.clear()
        self._ports.clear()

    def __enter__(self) -> NetnsHosts:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
