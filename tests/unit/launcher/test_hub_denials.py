"""The hub's refusal count from Zenoh 1.10.2's access-control trace (lines as the hub's pipe receives them)."""

from __future__ import annotations

from services.launcher.hub_denials import DenialBook, TraceReader

PREFIX = "\x1b[2m2026-12-12T14:41:08.219829Z\x1b[0m \x1b[35mTRACE\x1b[0m rx-0 ThreadId(08) "
TARGET = "\x1b[2mzenoh::net::routing::interceptor::access_control\x1b[0m\x1b[2m:\x1b[0m "
ZID = "59330ce5e7da282ad2050c22948c2104"
VIEWER = f"{ZID} on Interface(lo)+Username(viewer)+Transport(Tcp)+{ZID}"
KEY = "pushlab/demo/robot/execute_push"


def _line(text: str, thread: str = "rx-0") -> str:
    return PREFIX.replace("rx-0", thread) + TARGET + text + "\n"


def _count(lines: list[str]) -> DenialBook:
    reader, book = TraceReader(), DenialBook()
    for line in lines:
        decision = reader.read(line)
        if decision is not None:
            book.add(decision)
    return book


def test_refused_puts_and_queries_are_counted_per_role_operation_and_key() -> None:
    lines = [_line(f"{VIEWER} is unauthorized to Put (ingress) on {KEY}") for _ in range(5)]
    lines.append(_line(f"{VIEWER} is unauthorized to Query (ingress) on {KEY}"))
    book = _count(lines)
    assert book.denied == {("viewer", "Put", KEY): 5, ("viewer", "Query", KEY): 1}


def test_a_cached_refusal_names_the_role_an_earlier_line_gave_its_zid() -> None:
    lines = [
        _line(f"{VIEWER} is authorized to Declare/Undeclare Subscriber (ingress) on pushlab/demo/**"),
        _line(f"Using cached result: {ZID} is unauthorized to Put (ingress) on {KEY}"),
        _line(f"Using cached result: {ZID} is unauthorized to Put (ingress) on {KEY}"),
    ]
    assert _count(lines).denied == {("viewer", "Put", KEY): 2}


def test_permissions_cached_for_a_declared_key_and_deliveries_are_not_refusals() -> None:
    robot = VIEWER.replace("viewer", "robot")
    lines = [
        _line(f"ACL (ingress): caching permissions for `{KEY}` ..."),
        _line(f"{robot} is authorized to Declare/Undeclare Queryable (ingress) on {KEY}"),
        _line(f"{robot} is unauthorized to Put (ingress) on {KEY}"),  # worked out for the cache, never attempted
        _line(f"{robot} is unauthorized to Query (ingress) on {KEY}"),
        _line(f"{VIEWER} is unauthorized to Put (egress) on pushlab/demo/sim/heartbeat", thread="rx-1"),  # delivery
        _line(f"{VIEWER} is authorized to Put (ingress) on pushlab/demo/x", thread="rx-1"),
        "hub ready: router on tcp/127.0.0.1:7447\n",
    ]
    assert _count(lines).denied == {}


def test_a_refusal_after_the_cache_burst_on_another_key_counts() -> None:
    lines = [
        _line(f"ACL (ingress): caching permissions for `{KEY}` ..."),
        _line(f"{VIEWER} is unauthorized to Put (ingress) on {KEY}"),  # the cache burst
        _line(f"{VIEWER} is unauthorized to Put (ingress) on pushlab/demo/sim/reset_object"),  # an operation
        _line(f"{VIEWER} is unauthorized to Put (ingress) on {KEY}"),  # the burst is over: an operation
    ]
    assert _count(lines).denied == {
        ("viewer", "Put", "pushlab/demo/sim/reset_object"): 1,
        ("viewer", "Put", KEY): 1,
    }


def test_allowed_operations_from_the_cache_are_passed_over_without_losing_what_follows() -> None:
    allowed = _line(f"Using cached result: {ZID} is authorized to Put (ingress) on pushlab/demo/sim/heartbeat")
    lines = [
        _line(f"{VIEWER} is authorized to Declare/Undeclare Subscriber (ingress) on pushlab/demo/**"),
        *[allowed] * 50,
        _line(f"ACL (ingress): caching permissions for `{KEY}` ..."),
        _line(f"{VIEWER} is unauthorized to Put (ingress) on {KEY}"),  # the cache burst
        allowed,  # ends the burst (read in full: a fill is under way)
        _line(f"{VIEWER} is unauthorized to Put (ingress) on {KEY}"),  # an operation
        *[allowed] * 50,
        _line(f"Using cached result: {ZID} is unauthorized to Put (ingress) on {KEY}"),
    ]
    assert _count(lines).denied == {("viewer", "Put", KEY): 2}


def test_the_reader_knows_trace_lines_from_the_hubs_own() -> None:
    reader = TraceReader()
    assert reader.is_trace(_line("anything"))
    assert not reader.is_trace("hub ready: router on tcp/127.0.0.1:7447")


def test_a_tls_refusal_is_read_in_the_labs_words_and_other_lines_are_not():
    from services.launcher.hub_denials import tls_refusal

    stamp = "\x1b[2m2026-12-21T20:50:29.053176Z\x1b[0m \x1b[33m WARN\x1b[0m acc-0 ThreadId(05) "
    line = (
        stamp + "\x1b[2mzenoh_link_tls::unicast\x1b[0m\x1b[2m:\x1b[0m invalid peer certificate: BadSignature. "
        "Hint: increase the system open file limit."
    )
    not_ours = "invalid peer certificate: BadSignature: its certificate was not signed by this lab's CA"
    assert tls_refusal(line) == not_ours
    assert tls_refusal("WARN zenoh_link_tls::unicast: peer sent no certificates.").startswith(
        "peer sent no certificates: it presented no client certificate"
    )
    assert tls_refusal("hub ready: router on tcp/127.0.0.1:7447") is None
