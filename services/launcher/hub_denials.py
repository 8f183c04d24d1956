"""Operations the hub's access control refused, read from Zenoh's access-control trace (the only place Zenoh says
so: a refused put is dropped silently, a refused query gets zero replies). Pure: lines in, counts out."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_TRACE = re.compile(r"TRACE (?P<thread>\S+) .*?zenoh::net::routing::interceptor::access_control: (?P<text>.*)$")
_CACHING = re.compile(r"caching permissions for `(?P<key>[^`]*)`")
_DECISION = re.compile(
    r"^(?P<cached>Using cached result: )?(?P<zid>[0-9a-f]+)(?: on \S*?Username\((?P<role>[^)]*)\)\S*)? "
    r"is (?P<verdict>authorized|unauthorized) to (?P<message>.+?) \((?P<flow>ingress|egress)\) on (?P<key>\S+)"
)
#: the operations a client makes (ingress); declarations are left out: Zenoh evaluates every message kind for a
#: declared key at once (its permission cache), which would count refusals nobody attempted
_OPERATIONS = ("Put", "Delete", "Query")
#: an operation Zenoh allowed from its cache: counts nothing, names no role (a full line does); it only ends a
#: cache fill on its thread
_FROM_CACHE, _ALLOWED = "Using cached result: ", " is authorized to "
#: the trace target the hub sets (RUST_LOG syntax): errors of everything, access-control decisions in full, the TLS
#: link's warnings (a client refused for its certificate, mTLS, says why there)
TRACE_FILTER = "error,zenoh_link_tls=warn,zenoh::net::routing::interceptor::access_control=trace"


_TLS = re.compile(r"zenoh_link_tls::\w+: (?P<text>.*?)(?:\. Hint: .*)?$")
#: what Zenoh's TLS link says when it refuses a client, in the lab's words (mTLS, `[bus].tls_client_certificates`)
_TLS_MEANING = {
    "peer sent no certificates": "it presented no client certificate (export its credential again: "
    "`pushlab keys --export`)",
    "BadSignature": "its certificate was not signed by this lab's CA",
    "UnknownIssuer": "its certificate was not signed by this lab's CA",
    "Expired": "its certificate has expired (`pushlab keys --export` a new one)",
}


def tls_refusal(line: str) -> str | None:
    """Why the hub's TLS link refused a client, from one of Zenoh's log lines (None: not such a line)."""
    if "zenoh_link_tls" not in line:  # every routed message passes here: the cheap test first
        return None
    m = _TLS.search(_ANSI.sub("", line).strip())
    if m is None:
        return None
    text = m["text"].strip().rstrip(".")
    meaning = next((v for k, v in _TLS_MEANING.items() if k in text), "")
    return f"{text}: {meaning}" if meaning else text


@dataclass(frozen=True)
class Decision:
    role: str
    allowed: bool
    message: str
    flow: str
    key: str


@dataclass
class TraceReader:
    """Access-control trace lines in, decisions on operations out. A decision made while Zenoh fills its cache
    for a key (right after "caching permissions for `key`", on the same thread, on that key) is not an operation;
    a cached one names only the transport's zid, whose role an earlier full line gave."""

    roles: dict[str, str] = field(default_factory=dict)
    _caching: dict[str, str] = field(default_factory=dict)  # thread -> key being cached

    def is_trace(self, line: str) -> bool:
        return "zenoh::net::routing::interceptor::access_control" in line

    def read(self, line: str) -> Decision | None:
        if not self._caching and _FROM_CACHE in line and _ALLOWED in line:
            return None  # most lines by far (each routed message, each way): nothing to count and no state to end
        trace = _TRACE.search(_ANSI.sub("", line))
        if trace is None:
            return None
        thread, text = trace["thread"], trace["text"]
        caching = _CACHING.search(text)
        if caching is not None:
            self._caching[thread] = caching["key"]
            return None
        m = _DECISION.search(text)
        if m is None:
            return None
        if m["role"]:
            self.roles[m["zid"]] = m["role"]
        if not m["cached"] and self._caching.get(thread) == m["key"]:
            return None
        self._caching.pop(thread, None)
        role = m["role"] or self.roles.get(m["zid"], f"zid {m['zid']}")
        return Decision(role, m["verdict"] == "authorized", m["message"], m["flow"], m["key"])


@dataclass
class DenialBook:
    """Refused operations per (role, operation, key)."""

    denied: Counter[tuple[str, str, str]] = field(default_factory=Counter)
    #: TLS handshakes the hub refused, per reason (`tls_refusal`)
    tls_refused: Counter[str] = field(default_factory=Counter)

    def add(self, decision: Decision) -> bool:
        """Count `decision` if it is a refused operation; True if it was."""
        if decision.allowed or decision.flow != "ingress" or decision.message not in _OPERATIONS:
            return False
        self.denied[(decision.role, decision.message, decision.key)] += 1
        return True
