"""`pushlab bench fuzz`: a running lab (launcher, recorder, sim, robot, camera, learner, planner as processes) under
hostile input.

A peer on the bus sends malformed payloads on every typed stream key and malformed requests to every queryable;
a client hammers the sim's RTDE port (30004) with mutated packets and its dashboard (29999) with garbage lines.
Valid messages are interleaved with the malformed ones. The baseline is the same lab over a quiet window before
the fuzz: its arm-state rate and heartbeat gaps, and one push's wall time. What must hold:
no service crashes or restarts; every malformed stream payload is in the recorder's MCAP as `rejected` (counted)
and every valid one is there as a message; every malformed request is answered "bad request"; the robot keeps
its arm (no `arm_lost`) and a push after the fuzz succeeds.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import signal
import socket
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zenoh

from lab_config import LabConfig, load_lab_config
from protocols import rtde_wire as wire
from protocols import topics
from protocols.bus import Bus
from protocols.mcap_log import ReadReport, read_bus_messages
from protocols.message_examples import EXAMPLES
from protocols.messages import CameraFrameHeader, Heartbeat, LogEvent, ObjectPose, PushRequest
from protocols.push_geometry import sample_push
from services.runtime.bounded_wait import wait_until
from services.runtime.goal_line import Goal
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.lab_watch import ServiceStatusWatch
from services.runtime.python_process import REPO, python_process
from services.runtime.service_processes import lab_file_text, sim_sections
from services.tools.bench.hostile_payloads import frame_mutations, mutations
from services.tools.bench.rtde_mutations import rtde_mutations
from services.tools.bench.rtde_oracle import REPLIES, Expected, RtdeOracle, dashboard_reply

ADDRESS = "127.0.0.11"
#: every service of the bench's lab (`lab_text`): each must run before the fuzz (the learner's and the planner's
#: queryables are fuzzed too; a planner still starting answers nothing) and keep its pid through it
SERVICES = ("recorder", "sim", "robot", "camera", "learner", "planner")
#: every VALID_EVERY-th payload on the bus is a valid event the MCAP must hold
VALID_EVERY = 10
#: malformed requests in flight at once per queryable
QUERY_WINDOW = 64
QUIET_WINDOW_S = 3.0


@dataclass
class Window:
    """Arm-state rate and the longest heartbeat gap of the lab's services over a stretch of time."""

    seconds: float = 0.0
    arm_states: int = 0
    max_heartbeat_gap_s: float = 0.0

    @property
    def arm_state_hz(self) -> float:
        return self.arm_states / self.seconds if self.seconds > 0 else 0.0


@dataclass
class FuzzFigures:
    per_key: int
    stream_keys: list[str] = field(default_factory=list)
    malformed_sent: Counter[str] = field(default_factory=Counter)
    valid_sent: int = 0
    queries_sent: Counter[str] = field(default_factory=Counter)
    queries_refused: Counter[str] = field(default_factory=Counter)
    queries_other: list[str] = field(default_factory=list)
    rtde_packets: int = 0
    rtde_connections: int = 0
    rtde_closed_by_sim: int = 0
    rtde_by_kind: Counter[str] = field(default_factory=Counter)
    rtde_mismatches: Counter[str] = field(default_factory=Counter)  # packets the sim did not treat as a UR would
    rtde_examples: list[str] = field(default_factory=list)  # the first mismatches (RTDE and dashboard)
    dashboard_lines: int = 0
    dashboard_mismatches: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    restarts: dict[str, int] = field(default_factory=dict)
    pids_before: dict[str, int | None] = field(default_factory=dict)
    pids_after: dict[str, int | None] = field(default_factory=dict)
    rejected_reported: dict[str, int] = field(default_factory=dict)
    arm_lost_events: int = 0
    baseline: Window = field(default_factory=Window)
    during: Window = field(default_factory=Window)
    push_before_s: float = math.nan
    push_after_s: float = math.nan
    push_after: str = ""
    logged_rejected: Counter[str] = field(default_factory=Counter)
    logged_valid: int = 0
    log_damage: list[str] = field(default_factory=list)

    @property
    def crashes_or_restarts(self) -> int:
        changed = sum(1 for s in SERVICES if self.pids_before.get(s) != self.pids_after.get(s))
        return changed + sum(self.restarts.values())

    def judge(self, goal: Goal) -> None:
        """Every condition of the fuzz bench into `goal` (limits `restarts`, `rtde_mismatches`,
        `arm_state_ratio`: `pushlab bench fuzz`)."""
        goal.judge("restarts", self.crashes_or_restarts, f"{self.crashes_or_restarts} crashes or restarts")
        malformed, logged = sum(self.malformed_sent.values()), sum(self.logged_rejected.values())
        goal.require(
            "every malformed payload kept in the MCAP as rejected",
            self.logged_rejected == self.malformed_sent,
            f"{logged:,}/{malformed:,} payloads kept as rejected",
        )
        goal.require(
            "every valid event among them logged",
            self.logged_valid == self.valid_sent,
            f"{self.logged_valid:,}/{self.valid_sent:,} valid events",
        )
        sent, refused = sum(self.queries_sent.values()), sum(self.queries_refused.values())
        goal.require(
            "every malformed request answered 'bad request'",
            self.queries_refused == self.queries_sent and not self.queries_other,
            f"{refused:,}/{sent:,} requests refused",
        )
        wrong = sum(self.rtde_mismatches.values())
        goal.judge("rtde_mismatches", wrong, f"{wrong:,} of {self.rtde_packets:,} RTDE packets not as a UR treats them")
        goal.require(
            "every garbage dashboard line answered 'could not understand'",
            self.dashboard_mismatches == 0 and self.dashboard_lines > 0,
            f"{self.dashboard_lines - self.dashboard_mismatches:,}/{self.dashboard_lines:,} dashboard lines",
        )
        base = self.baseline.arm_state_hz
        ratio = self.during.arm_state_hz / base if base > 0 else None
        goal.judge(
            "arm_state_ratio",
            ratio,
            f"arm_state {self.during.arm_state_hz:.0f} Hz under fuzz vs {base:.0f} Hz quiet"
            + (f" ({ratio:.2f}x)" if ratio is not None else ""),
        )
        goal.require("no traceback or log damage", not self.log_damage, f"{len(self.log_damage)} log problems")
        goal.require("the arm kept", self.arm_lost_events == 0, f"{self.arm_lost_events} arm_lost events")
        goal.require("a push after the fuzz ok", self.push_after == "ok", f"push after: {self.push_after or '-'}")


class FuzzWatch(ServiceStatusWatch):
    """What the bench hears from the lab: statuses, heartbeats (gaps, rejected counts), arm states, robot events."""

    def __init__(self, bus: Bus) -> None:
        super().__init__(bus)
        self.beats: dict[str, Heartbeat] = {}
        self.last_beat_s: dict[str, float] = {}
        self.window = Window()
        self.arm_lost = 0
        self.truths: list[ObjectPose] = []
        bus.subscribe(topics.HEARTBEAT, self._on_beat)
        bus.subscribe(topics.ARM_STATE, lambda m, k: self._count_arm_state())
        bus.subscribe(topics.EVENT, self._on_event, service="robot")
        bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: self.truths.append(m))

    def _on_beat(self, beat: Heartbeat, key: str) -> None:
        now = time.monotonic()
        with self.lock:
            if beat.service in self.last_beat_s:
                gap = now - self.last_beat_s[beat.service]
                self.window.max_heartbeat_gap_s = max(self.window.max_heartbeat_gap_s, gap)
            self.last_beat_s[beat.service] = now
            self.beats[beat.service] = beat

    def _count_arm_state(self) -> None:
        with self.lock:
            self.window.arm_states += 1

    def _on_event(self, event: LogEvent, key: str) -> None:
        if event.event == "arm_lost":
            with self.lock:
                self.arm_lost += 1

    @contextlib.contextmanager
    def measuring(self, into: Window) -> Iterator[None]:
        with self.lock:
            self.window = into
        started = time.monotonic()
        try:
            yield
        finally:
            into.seconds = time.monotonic() - started
            with self.lock:
                self.window = Window()


def lab_text(directory: Path) -> str:
    sections = (
        "[launcher]\nstartup_timeout_s = 60.0\n"
        "[services.recorder]\nflush_period_s = 0.5\n"
        + sim_sections(ADDRESS, 1.0).replace("frame_rate_hz = 0.0", "frame_rate_hz = 2.0")
        + f'[services.robot]\narm_host = "{ADDRESS}"\n'
        + "[services.camera]\n"
        + f'[services.learner]\nenabled = true\nmodels_dir = "{directory / "models"}"\n'
        + "[services.planner]\nenabled = true\n"  # no model: its queryables answer, they have nothing to plan with
    )
    return lab_file_text(directory, "fuzz", sections)


def run_fuzz_bench(
    directory: Path, per_key: int, rtde_packets: int, dashboard_lines: int, progress: Callable[[str, int, int], None]
) -> FuzzFigures:
    """`progress(phase, done, total)` is called as the work goes."""
    directory.mkdir(parents=True, exist_ok=True)
    # the bench's own subscriptions hear its fuzz too: it counts what it sent, so its bus need not say so
    logging.getLogger("pushlab.bus").setLevel(logging.CRITICAL)
    cfg = directory / "lab.toml"
    cfg.write_text(lab_text(directory))
    lab = load_lab_config(cfg)
    figures = FuzzFigures(per_key=per_key)
    launcher = python_process(
        "services.tools.cli", "up", str(cfg), "--quiet", cwd=REPO, stop_signal=signal.SIGINT, stop_timeout_s=60
    )
    with launcher, lab_client(lab, "fuzzer", OPERATOR_ROLE).open(retry_for_s=60.0) as bus:
        watch = FuzzWatch(bus)
        _wait(lambda: watch.running(SERVICES), 120, "every service to run")
        _wait(lambda: bool(watch.truths), 30, "the box pose")
        figures.pids_before = watch.pids_of(SERVICES)
        with watch.measuring(figures.baseline):
            time.sleep(QUIET_WINDOW_S)  # the quiet baseline window is the measurement itself
        figures.push_before_s, _ = _one_push(bus, lab, watch, "before")
        rejected_before = {s: b.rejected_count for s, b in watch.beats.items()}
        with watch.measuring(figures.during):
            _timed(figures, "bus", lambda: fuzz_streams(bus, lab, per_key, figures, progress))
            _timed(figures, "queries", lambda: fuzz_queries(bus, lab, per_key, figures, progress))
            _timed(figures, "rtde", lambda: fuzz_rtde(ADDRESS, rtde_packets, figures, progress))
            _timed(figures, "dashboard", lambda: fuzz_dashboard(ADDRESS, dashboard_lines, figures))
        time.sleep(2 * lab.launcher.heartbeat_timeout_s)  # long enough for a hung service to be noticed
        figures.push_after_s, figures.push_after = _one_push(bus, lab, watch, "after")
        figures.pids_after = watch.pids_of(SERVICES)
        with watch.lock:
            figures.restarts = {s: watch.statuses[s].restarts for s in SERVICES if s in watch.statuses}
            figures.arm_lost_events = watch.arm_lost
            figures.rejected_reported = {
                s: b.rejected_count - rejected_before.get(s, 0) for s, b in watch.beats.items()
            }
    _read_log(directory, lab, figures)
    return figures


def _timed(figures: FuzzFigures, phase: str, work: Callable[[], None]) -> None:
    started = time.monotonic()
    work()
    figures.seconds[phase] = time.monotonic() - started


def _wait(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    wait_until(condition, timeout_s, f"fuzz bench: {what}", error=RuntimeError)


def _one_push(bus: Bus, lab: LabConfig, watch: FuzzWatch, name: str) -> tuple[float, str]:
    rng = np.random.default_rng(len(name))
    pose = watch.truths[-1].pose
    request = PushRequest(
        request_id=f"fuzz-{name}", object_pose=pose, push=sample_push(rng, lab.cell.box.footprint, 0.02)
    )
    started = time.monotonic()
    reply = bus.query(topics.EXECUTE_PUSH, request, timeout_s=60)
    return time.monotonic() - started, "ok" if reply.ok else reply.reason


# --- the bus -------------------------------------------------------------------------------------------
def stream_keys(lab_id: str) -> list[tuple[str, topics.StreamTopic]]:
    """One concrete key per typed stream (a topic every service publishes is aimed at the robot's)."""
    return [
        (t.key(lab_id, "robot") if t.service == topics.EACH_SERVICE else t.key(lab_id), t) for t in topics.all_streams()
    ]


def _malformed(topic: topics.StreamTopic, seed: int) -> Iterator[bytes]:
    if topic.binary:
        header = EXAMPLES[topic.model]
        assert isinstance(header, CameraFrameHeader)
        pixels = bytes(header.expected_raw_size_bytes() or 0)
        return (payload for _, payload in frame_mutations(header, pixels, seed))
    others = [e for m, e in EXAMPLES.items() if m is not topic.model]
    return (payload for _, payload in mutations(EXAMPLES[topic.model], others, seed))


def fuzz_streams(
    bus: Bus, lab: LabConfig, per_key: int, figures: FuzzFigures, progress: Callable[[str, int, int], None]
) -> None:
    """`per_key` malformed payloads on every typed stream key, round robin, a valid event every VALID_EVERY."""
    keys = stream_keys(lab.lab.lab_id)
    figures.stream_keys = [k for k, _ in keys]
    sources = [(key, _malformed(topic, seed)) for seed, (key, topic) in enumerate(keys)]
    valid = bus.publisher(topics.EVENT)
    total = per_key * len(keys)
    sent = 0
    for _ in range(per_key):
        for key, source in sources:
            bus.put_raw(key, next(source))
            figures.malformed_sent[key] += 1
            sent += 1
            if sent % VALID_EVERY == 0:
                valid.put(
                    LogEvent(service="fuzzer", level="info", event="valid", fields={"seq": str(figures.valid_sent)})
                )
                figures.valid_sent += 1
        if sent % 500 < len(keys):
            progress("bus", sent, total)
    progress("bus", total, total)


def fuzz_queries(
    bus: Bus, lab: LabConfig, per_key: int, figures: FuzzFigures, progress: Callable[[str, int, int], None]
) -> None:
    """`per_key` malformed requests to every queryable, QUERY_WINDOW at a time; each must come back refused."""
    total = per_key * len(topics.QUERIES)
    done = 0
    for seed, topic in enumerate(topics.QUERIES):
        key = topic.key(lab.lab.lab_id)
        others = [e for m, e in EXAMPLES.items() if m is not topic.request_model]
        source = (payload for _, payload in mutations(EXAMPLES[topic.request_model], others, 100 + seed))
        left = per_key
        while left:
            batch = [next(source) for _ in range(min(QUERY_WINDOW, left))]
            pending = [bus.session.get(key, payload=payload, timeout=30.0) for payload in batch]
            for replies in pending:
                figures.queries_sent[key] += 1
                _count_reply(key, replies, figures)
            left -= len(batch)
            done += len(batch)
            progress("queries", done, total)


def _count_reply(key: str, replies: Iterator[zenoh.Reply], figures: FuzzFigures) -> None:
    for reply in replies:
        if reply.err is not None and reply.err.payload.to_string().startswith("bad request: "):
            figures.queries_refused[key] += 1
        elif reply.ok is not None:
            figures.queries_other.append(f"{key}: answered a malformed request")
        else:
            figures.queries_other.append(f"{key}: {reply.err.payload.to_string()[:120] if reply.err else '?'}")
        return
    figures.queries_other.append(f"{key}: no reply")


# --- the controller's ports ----------------------------------------------------------------------------
#: how long a reply, or the close of a connection, may take before it counts as missing
REPLY_TIMEOUT_S = 2.0
#: judged outcomes kept as examples in the report
MAX_EXAMPLES = 20


def fuzz_rtde(address: str, packets: int, figures: FuzzFigures, progress: Callable[[str, int, int], None]) -> None:
    """`packets` mutated RTDE packets to 30004, one connection after another, each judged against what a UR
    controller does with it (`rtde_oracle`): the reply of its type, silence, or the close of that connection
    (then the next one opens)."""
    source = rtde_mutations(seed=1)
    sent = 0
    while sent < packets:
        figures.rtde_connections += 1
        with socket.create_connection((address, 30004), timeout=REPLY_TIMEOUT_S) as sock:
            connection = JudgedRtdeConnection(sock)
            while sent < packets and not connection.over:
                kind, data = next(source)
                problems = connection.send(data)
                sent += 1
                figures.rtde_by_kind[kind] += 1
                if problems:
                    figures.rtde_mismatches[kind] += 1
                    if len(figures.rtde_examples) < MAX_EXAMPLES:
                        figures.rtde_examples.append(f"{kind} {data[:24].hex()}...: {'; '.join(problems)}")
                if sent % 2000 == 0:
                    progress("rtde", sent, packets)
            figures.rtde_closed_by_sim += connection.closed_by_sim
    figures.rtde_packets = sent
    progress("rtde", packets, packets)


class JudgedRtdeConnection:
    """One client connection to the RTDE port: each send is judged by the oracle against what comes back."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.settimeout(REPLY_TIMEOUT_S)
        self.oracle = RtdeOracle()
        self.replies = wire.PacketReader()
        self.received: list[tuple[int, bytes]] = []
        self.closed_by_sim = False
        self.over = False  # the connection ended, as expected or not

    def send(self, data: bytes) -> list[str]:
        """Send `data`; the problems, if any, with what the sim did about the packets it completes."""
        expectations = self.oracle.feed(data)
        try:
            self.sock.sendall(data)
        except OSError as exc:
            self.over = True
            return [f"the sim had closed the connection ({exc.__class__.__name__})"]
        problems: list[str] = []
        for expected in expectations:
            if expected.reply is not None:
                problems += self._check_reply(expected)
            elif expected.close:
                self.over = True
                if not self._closes():
                    problems.append(f"not closed after {expected.close}")
            if self.over:
                break
        return problems

    def _check_reply(self, expected: Expected) -> list[str]:
        got = self._next_reply()
        want = chr(expected.reply or 0)
        if got is None:
            self.over = True
            return [f"no '{want}' reply ({'closed' if self.closed_by_sim else 'timed out'})"]
        kind, payload = got
        if kind != expected.reply:
            return [f"'{chr(kind)}' answered where '{want}' was due"]
        size = REPLIES.get(kind)
        if size is not None and len(payload) != size:
            return [f"'{want}' reply of {len(payload)} bytes, not {size}"]
        self.oracle.learn(expected, payload)
        if expected.accepted is not None and payload and (payload[0] > 0) != expected.accepted:
            return [f"'{want}' {'refused' if expected.accepted else 'accepted'} where a controller would not"]
        return []

    def _next_reply(self) -> tuple[int, bytes] | None:
        """The next reply packet, skipping streamed data packages; None on a close or after REPLY_TIMEOUT_S (a
        started stream keeps sending data packages, so the wait is bounded by the clock, not by silence)."""
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        while True:
            while self.received:
                kind, payload = self.received.pop(0)
                if kind != wire.DATA_PACKAGE:
                    return kind, payload
            if time.monotonic() > deadline or not self._read():
                return None

    def _closes(self) -> bool:
        """Whether the sim closes the connection within REPLY_TIMEOUT_S (streamed packages may come first)."""
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        while time.monotonic() < deadline and self._read():
            self.received.clear()
        return self.closed_by_sim

    def _read(self) -> bool:
        """More packets from the sim into `received`; False on a close or a timeout."""
        try:
            chunk = self.sock.recv(65536)
        except TimeoutError:
            return False
        except OSError:
            chunk = b""
        if not chunk:
            self.closed_by_sim = True
            return False
        try:
            self.received += list(self.replies.feed(chunk))
        except wire.RtdeProtocolError as exc:
            self.received.append((0, f"unframed bytes from the sim: {exc}".encode()))
        return True


def fuzz_dashboard(address: str, lines: int, figures: FuzzFigures) -> None:
    """Garbage lines to the dashboard (29999): never valid commands, which would legitimately stop the program.
    Each must be answered, on one line, with what UR's dashboard says of a line it cannot understand."""
    rng = np.random.default_rng(2)
    sent = 0
    while sent < lines:
        with socket.create_connection((address, 29999), timeout=5.0) as sock:
            sock.settimeout(5.0)
            replies = sock.makefile("rb")
            replies.readline()  # the welcome line
            for _ in range(min(200, lines - sent)):
                junk = rng.bytes(int(rng.integers(1, 200))).replace(b"\n", b"")
                sock.sendall(junk + b"\n")
                answer = replies.readline().rstrip(b"\n").decode(errors="replace")
                sent += 1
                if answer != dashboard_reply(junk):
                    figures.dashboard_mismatches += 1
                    if len(figures.rtde_examples) < MAX_EXAMPLES:
                        figures.rtde_examples.append(f"dashboard {junk[:16].hex()}...: answered {answer[:60]!r}")
    figures.dashboard_lines = sent


# --- afterwards -----------------------------------------------------------------------------------------
def _read_log(directory: Path, lab: LabConfig, figures: FuzzFigures) -> None:
    """Count in the session MCAP what the recorder kept (the fuzzer's rejected payloads per key, its valid events);
    any traceback in a service's log is a problem too."""
    for service_log in sorted((directory / "runs").glob("*/logs/*.log")):
        if "Traceback" in service_log.read_text(errors="replace"):
            figures.log_damage.append(f"{service_log.name} holds a Python traceback")
    logs = sorted((directory / "runs").glob("*/*.mcap"))
    if len(logs) != 1:
        figures.log_damage.append(f"{len(logs)} session MCAP files, expected 1 (a recorder restart?)")
        return
    report = ReadReport()
    fuzzed = set(figures.stream_keys)
    valid_key = topics.EVENT.key(lab.lab.lab_id, "fuzzer")
    seqs = []
    for message in read_bus_messages(logs[0], report):
        if message.role == "rejected" and message.key in fuzzed:
            figures.logged_rejected[message.key] += 1
        elif message.key == valid_key and message.role == "message":
            seqs.append(int(json.loads(message.payload)["fields"]["seq"]))
    figures.logged_valid = len(set(seqs))
    figures.log_damage += report.problems()
    if not report.recovery.finished:
        figures.log_damage.append("the recorder did not finish its file")
