"""The simulated controller's network face: RTDE (30004), dashboard (29999) and script (30003) servers on one
loopback address, as the unmodified ur_rtde client expects them (see shared/reference/rtde-server-facts.md).

Each connection has its own thread; each started RTDE connection streams on its own thread at its requested
frequency on the wall clock, whatever the physics does. A connection that breaks the protocol is closed;
the others keep being served.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import select
import socket
import struct
import termios
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

from protocols import rtde_wire as wire
from services.runtime.bounded_wait import wait_until
from services.sim.registers import RegisterStore
from services.sim.robot_state import RobotState, output_getter
from services.sim.script_upload import ScriptProgram, parse_program, split_programs

log = logging.getLogger("pushlab.sim.rtde")

ACCEPT_POLL_S = 0.2
MAX_SETUP_INPUT_RECIPES = 255
#: the longest an uploaded program waits for the RTDE inputs sent before it to be applied (a real controller takes
#: ~0.1 s or more to start a program; the sim starts it at the next control cycle, so it orders the two itself)
INPUTS_BEFORE_PROGRAM_WAIT_S = 0.25


@dataclass(frozen=True)
class ControllerIdentity:
    version: tuple[int, int, int, int]  # major, minor, bugfix, build
    serial_number: str = "20185500001"

    @property
    def stream_hz_default(self) -> float:
        """ur_rtde picks 500 Hz for e-Series (major > 3), 125 Hz for CB3; servers accept what is asked."""
        return 500.0 if self.version[0] > 3 else 125.0

    @property
    def version_text(self) -> str:
        return ".".join(str(v) for v in self.version)


class ControllerPort(Protocol):
    """What the servers need of the controller behind them (the simulated one: `controller.SimController`).
    Every method may be called from any server thread."""

    registers: RegisterStore

    def state(self) -> RobotState:
        """The state the RTDE stream reports, as of the last control cycle."""
        ...

    def load_program(self, program: ScriptProgram) -> None:
        """A program arrived on the script port: run it from the next control cycle."""
        ...

    def stop_program(self) -> None: ...

    def program_running(self) -> bool: ...

    def protective_stopped(self) -> bool: ...

    def unlock_protective_stop(self) -> None: ...


#: connections closed for protocol errors are logged: the first few, then one in LOG_EVERY_ERRORS (a hostile
#: client must not fill the disk through the sim's log)
LOG_FIRST_ERRORS = 5
LOG_EVERY_ERRORS = 1000


@dataclass
class ServerStats:
    rtde_connections: int = 0
    protocol_errors: int = 0
    refused_inputs: int = 0
    programs_received: int = 0
    max_stream_gap_s: float = 0.0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def count_protocol_error(self) -> int:
        with self.lock:
            self.protocol_errors += 1
            return self.protocol_errors

    def note_gap(self, gap_s: float) -> None:
        with self.lock:
            self.max_stream_gap_s = max(self.max_stream_gap_s, gap_s)


class RtdeServer:
    def __init__(
        self, host: str, ports: tuple[int, int, int], identity: ControllerIdentity, controller: ControllerPort
    ) -> None:
        self.host = host
        self.rtde_port, self.dashboard_port, self.script_port = ports
        self.identity = identity
        self.controller = controller
        self.registers = controller.registers
        self.stats = ServerStats()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._sockets: list[socket.socket] = []
        self._input_owner: dict[str, int] = {}
        self._owner_lock = threading.Lock()
        self._next_conn_id = 0
        self._sessions: dict[int, _RtdeSession] = {}

    # --- lifecycle ------------------------------------------------------------------------------------
    def start(self) -> None:
        for port, handler in (
            (self.rtde_port, self._serve_rtde),
            (self.dashboard_port, self._serve_dashboard),
            (self.script_port, self._serve_script),
        ):
            sock = socket.create_server((self.host, port), reuse_port=False)
            sock.settimeout(ACCEPT_POLL_S)
            self._sockets.append(sock)
            self._spawn(self._accept_loop, sock, handler, name=f"accept-{port}")

    def close(self) -> None:
        self._stop.set()
        for sock in self._sockets:
            sock.close()
        for t in self._threads:
            t.join(timeout=2.0)

    def _spawn(self, target: Callable[..., None], *args: object, name: str) -> None:
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads = [x for x in self._threads if x.is_alive()] + [t]

    def _accept_loop(self, server: socket.socket, handler: Callable[[socket.socket, int], None]) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._next_conn_id += 1
            self._spawn(self._guarded, handler, conn, self._next_conn_id, name=f"conn-{self._next_conn_id}")

    def _received(self, conn: socket.socket) -> Iterator[bytes]:
        """What a client sends, chunk by chunk, until it closes or the server stops (checked every 0.5 s)."""
        conn.settimeout(0.5)
        while not self._stop.is_set():
            try:
                data = conn.recv(65536)
            except TimeoutError:
                continue
            if not data:
                return
            yield data

    def _guarded(self, handler: Callable[[socket.socket, int], None], conn: socket.socket, conn_id: int) -> None:
        try:
            handler(conn, conn_id)
        except (OSError, ConnectionError):
            pass
        except wire.RtdeProtocolError as exc:
            count = self.stats.count_protocol_error()
            if count <= LOG_FIRST_ERRORS or count % LOG_EVERY_ERRORS == 0:
                log.warning("RTDE connection %d closed: %s (%d protocol errors so far)", conn_id, exc, count)
        except Exception:
            self.stats.count_protocol_error()
            log.exception("connection %d failed", conn_id)
        finally:
            self._release_inputs(conn_id)
            conn.close()

    # --- RTDE -----------------------------------------------------------------------------------------
    def _serve_rtde(self, conn: socket.socket, conn_id: int) -> None:
        self.stats.rtde_connections += 1
        session = _RtdeSession(self, conn, conn_id)
        reader = wire.PacketReader()
        self._sessions[conn_id] = session
        conn.settimeout(0.5)
        try:
            while not self._stop.is_set():
                if not select.select([conn], [], [], 0.5)[0]:
                    continue
                with session.input_lock:  # what is read is applied before inputs_applied can look
                    data = conn.recv(65536)
                    if not data:
                        return
                    _ack_at_once(conn)
                    for kind, payload in reader.feed(data):
                        session.handle(kind, payload)
        finally:
            self._sessions.pop(conn_id, None)
            session.stop_streaming()

    def inputs_applied(self) -> bool:
        """Whether every RTDE connection has applied all that has arrived from it: nothing unread in its socket
        and nothing being handled."""
        for session in list(self._sessions.values()):
            with session.input_lock:
                if _unread_bytes(session.conn):
                    return False
        return True

    def inputs_in_flight(self) -> bool:
        """Whether some RTDE connection has input the controller has not applied yet: bytes unread in its socket,
        or a package being handled now. Never blocks (the physics thread asks it, holding the controller)."""
        for session in list(self._sessions.values()):
            if not session.input_lock.acquire(blocking=False):
                return True
            try:
                if _unread_bytes(session.conn):
                    return True
            finally:
                session.input_lock.release()
        return False

    def _wait_for_inputs_applied(self) -> None:
        """A client clears the command register (RTDE, 30004) before it uploads a program (30003), and a new
        program reads that register first: the program starts after what the client sent before it, as on a
        controller whose program start takes far longer than an RTDE input's (a stale command run again by the
        new program otherwise, seen on a loaded host). Bounded: a client that never stops streaming waits
        INPUTS_BEFORE_PROGRAM_WAIT_S at most."""
        with contextlib.suppress(TimeoutError):  # past the bound the program starts all the same
            wait_until(self.inputs_applied, INPUTS_BEFORE_PROGRAM_WAIT_S, "RTDE inputs applied", period_s=0.0005)

    def note_refused_input(self, conn_id: int, why: str) -> None:
        """An input field with a value a controller cannot take (NaN, out of range): the field is ignored, the
        connection stays; logged like a protocol error (the first few, then one in LOG_EVERY_ERRORS)."""
        with self.stats.lock:
            self.stats.refused_inputs += 1
            count = self.stats.refused_inputs
        if count <= LOG_FIRST_ERRORS or count % LOG_EVERY_ERRORS == 0:
            log.warning("RTDE connection %d: %s (%d refused input values so far)", conn_id, why, count)

    def claim_inputs(self, conn_id: int, names: list[str]) -> bool:
        with self._owner_lock:
            if any(self._input_owner.get(n, conn_id) != conn_id for n in names):
                return False
            for n in names:
                self._input_owner[n] = conn_id
            self.registers.released_inputs.difference_update(names)
            return True

    def _release_inputs(self, conn_id: int) -> None:
        with self._owner_lock:
            held = [n for n, owner in self._input_owner.items() if owner == conn_id]
            for n in held:
                del self._input_owner[n]
            self.registers.released_inputs.update(held)  # what the sim-only stop-on-disconnect option looks at

    # --- dashboard ------------------------------------------------------------------------------------
    def _serve_dashboard(self, conn: socket.socket, conn_id: int) -> None:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        buf = b""
        for data in self._received(conn):
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                reply, close = self._dashboard_reply(line.decode(errors="replace").strip())
                conn.sendall(reply.encode() + b"\n")
                if close:
                    return

    def _dashboard_reply(self, command: str) -> tuple[str, bool]:
        """The reply line to one dashboard command, and whether to close the connection after it."""
        hooks, ident = self.controller, self.identity
        cmd = command.lower()
        safety = "PROTECTIVE_STOP" if hooks.protective_stopped() else "NORMAL"
        running = hooks.program_running()
        dynamic: dict[str, Callable[[], str]] = {
            "polyscopeversion": lambda: f"URSoftware {ident.version_text} (pushlab sim)",
            "get serial number": lambda: ident.serial_number,
            "play": lambda: "Starting program" if running else "Failed to execute: play",
            "safetymode": lambda: f"Safetymode: {safety}",
            "safetystatus": lambda: f"Safetystatus: {safety}",
            "programstate": lambda: "PLAYING rtde_control" if running else "STOPPED <unnamed>",
            "running": lambda: f"Program running: {'true' if running else 'false'}",
        }
        if cmd == "stop":
            hooks.stop_program()
            return "Stopped", False
        if cmd == "unlock protective stop":
            hooks.unlock_protective_stop()
            return "Protective stop releasing", False
        if cmd in dynamic:
            return dynamic[cmd](), False
        if cmd in _DASHBOARD_FIXED_REPLIES:
            return _DASHBOARD_FIXED_REPLIES[cmd], cmd == "quit"
        if cmd.startswith("load "):
            return f"Loading program: {command[5:]}", False
        return f"could not understand: '{command}'", False

    # --- script port ----------------------------------------------------------------------------------
    def _serve_script(self, conn: socket.socket, conn_id: int) -> None:
        buffer = ""
        for data in self._received(conn):
            buffer += data.decode(errors="replace")
            programs, buffer = split_programs(buffer)
            for text in programs:
                self.stats.programs_received += 1
                program = parse_program(text)
                self._wait_for_inputs_applied()
                self.controller.load_program(program)


#: dashboard commands whose reply never changes (UR dashboard server reference)
_DASHBOARD_FIXED_REPLIES = {
    "is in remote control": "true",
    "pause": "Pausing program",
    "close popup": "closing popup",
    "close safety popup": "closing safety popup",
    "robotmode": "Robotmode: RUNNING",
    "power on": "Powering on",
    "power off": "Powering off",
    "brake release": "Brake releasing",
    "get loaded program": "Loaded program: <unnamed>",
    "is program saved": "true <unnamed>",
    "quit": "Disconnected",
}


#: the fastest the RTDE stream goes in wall time when output registers change in quick succession
MAX_STREAM_HZ = 1000.0


class _RtdeSession:
    """One RTDE connection: setup replies in order, then a stream of output data packages."""

    def __init__(self, server: RtdeServer, conn: socket.socket, conn_id: int) -> None:
        self.server, self.conn, self.conn_id = server, conn, conn_id
        self.output: wire.Recipe | None = None
        self.frequency_hz = server.identity.stream_hz_default
        self.inputs: dict[int, wire.Recipe] = {}
        self.send_lock = threading.Lock()
        self.streaming = threading.Event()
        self.stream_thread: threading.Thread | None = None
        self.input_lock = threading.Lock()  # held while what was read from the socket is handled

    def send(self, data: bytes) -> None:
        with self.send_lock:
            self.conn.sendall(data)

    def handle(self, kind: int, payload: bytes) -> None:
        if kind == wire.REQUEST_PROTOCOL_VERSION:
            ok = len(payload) >= 2 and struct.unpack_from(">H", payload)[0] in (1, 2)
            self.send(wire.packet(kind, bytes([1 if ok else 0])))
        elif kind == wire.GET_URCONTROL_VERSION:
            self.send(wire.packet(kind, struct.pack(">IIII", *self.server.identity.version)))
        elif kind == wire.CONTROL_PACKAGE_SETUP_OUTPUTS:
            self._setup_outputs(payload)
        elif kind == wire.CONTROL_PACKAGE_SETUP_INPUTS:
            self._setup_inputs(payload)
        elif kind == wire.CONTROL_PACKAGE_START:
            ok = self.output is not None or bool(self.inputs)
            self.send(wire.packet(kind, bytes([1 if ok else 0])))
            if ok and self.output is not None:
                self.start_streaming()
        elif kind == wire.CONTROL_PACKAGE_PAUSE:
            self.stop_streaming()
            self.send(wire.packet(kind, bytes([1])))
        elif kind == wire.DATA_PACKAGE:
            self._data(payload)
        # TEXT_MESSAGE from a client: nothing to do

    def _setup_outputs(self, payload: bytes) -> None:
        frequency, names = wire.parse_output_setup(payload)
        types = [wire.field_type(n, "output") or "NOT_FOUND" for n in names]
        if frequency > 0:
            self.frequency_hz = min(frequency, 500.0)
        if names and "NOT_FOUND" not in types:
            self.output = wire.Recipe(1, tuple(names), tuple(types))
            self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, wire.setup_reply(1, types)))
        else:
            self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_OUTPUTS, wire.setup_reply(0, types)))

    def _setup_inputs(self, payload: bytes) -> None:
        names = wire.parse_names(payload)
        types = [wire.field_type(n, "input") or "NOT_FOUND" for n in names]
        if not names or "NOT_FOUND" in types:
            self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, wire.setup_reply(0, types)))
            return
        if not self.server.claim_inputs(self.conn_id, names):
            in_use = ["IN_USE" for _ in names]
            self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, wire.setup_reply(0, in_use)))
            return
        recipe_id = len(self.inputs) + 1
        if recipe_id > MAX_SETUP_INPUT_RECIPES:
            self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, wire.setup_reply(0, types)))
            return
        self.inputs[recipe_id] = wire.Recipe(recipe_id, tuple(names), tuple(types))
        self.send(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, wire.setup_reply(recipe_id, types)))

    def _data(self, payload: bytes) -> None:
        if not payload:
            raise wire.RtdeProtocolError("empty data package")
        recipe = self.inputs.get(payload[0])
        if recipe is None:
            raise wire.RtdeProtocolError(f"data package for unknown input recipe {payload[0]}")
        values = recipe.unpack(payload[1:])
        regs = self.server.registers
        ints: list[int] = []
        doubles: list[int] = []
        with regs.lock:
            for name, value in values.items():
                reg = wire.register(name)
                if reg is not None:
                    regs.table("input", reg[1])[reg[2]] = value
                    if reg[1] == "int":
                        ints.append(reg[2])
                    elif reg[1] == "double":
                        doubles.append(reg[2])
            for i in ints:
                regs.command_doubles[i] = frozenset(doubles)
            now = time.monotonic()
            for name in values:
                regs.input_updated_s[name] = now  # feeds a watchdog armed on it
            refused = regs.io.apply(values)
        for why in refused:
            self.server.note_refused_input(self.conn_id, why)
        regs.on_input()

    # --- streaming ----------------------------------------------------------------------------------
    def start_streaming(self) -> None:
        if self.stream_thread is None or not self.stream_thread.is_alive():
            self.streaming.set()
            self.stream_thread = threading.Thread(target=self._stream, name=f"stream-{self.conn_id}", daemon=True)
            self.stream_thread.start()

    def stop_streaming(self) -> None:
        self.streaming.clear()
        if self.stream_thread is not None and self.stream_thread is not threading.current_thread():
            self.stream_thread.join(timeout=1.0)

    def _stream(self) -> None:
        """Output data packages at the requested rate of wall time, and at once (at most MAX_STREAM_HZ) when the
        script changes an output register: a command's acknowledgement or a motion's end reaches the client in
        well under a period, at any real-time factor, without streaming faster. A stalled stream would crash the
        client: the period is kept whatever happens to the controller."""
        recipe = self.output
        assert recipe is not None
        period = 1.0 / self.frequency_hz
        min_gap = 1.0 / MAX_STREAM_HZ
        next_t = time.monotonic()
        last_sent = next_t
        regs = self.server.registers
        state_fields = [(i, output_getter(n, _zero(n))) for i, n in enumerate(recipe.names) if wire.register(n) is None]
        register_fields = [
            (i, regs.table(r[0], r[1]), r[2]) for i, n in enumerate(recipe.names) if (r := wire.register(n)) is not None
        ]
        values: list[object] = [None] * len(recipe.names)
        try:
            while self.streaming.is_set() and not self.server._stop.is_set():
                version = regs.output_version
                state = self.server.controller.state()
                for i, get in state_fields:
                    values[i] = get(state)
                with regs.lock:
                    for i, table, index in register_fields:
                        values[i] = table[index]
                self.send(wire.packet(wire.DATA_PACKAGE, recipe.pack(values)))
                now = time.monotonic()
                self.server.stats.note_gap(now - last_sent)
                last_sent = now
                next_t += period
                if next_t < now - 10 * period:
                    next_t = now  # fell far behind: do not burst to catch up
                with regs.outputs_changed:
                    if regs.output_version == version:
                        regs.outputs_changed.wait(max(0.0, next_t - now))  # a change notifies; else the period
                gap = time.monotonic() - last_sent
                if gap < min_gap:
                    time.sleep(min_gap - gap)
                if regs.output_version != version:
                    next_t = time.monotonic()  # an early package: the next period counts from it
        except OSError:
            return


def _ack_at_once(conn: socket.socket) -> None:
    """Acknowledge what was read now, not after Linux's delayed-ACK timer (40 ms): a client that sends small
    packages without TCP_NODELAY (ur_rtde's IO interface, which has no stream back to carry the ACKs) otherwise
    has its next package held by Nagle until then: measured, its second setStandardDigitalOut read back 40 ms
    (5 control cycles) later. The option lasts until the next receive, so it is set after each."""
    with contextlib.suppress(OSError):
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)


def _unread_bytes(conn: socket.socket) -> int:
    """Bytes that arrived in the socket and are not read yet (0 once it is closed)."""
    try:
        return struct.unpack("i", fcntl.ioctl(conn.fileno(), termios.FIONREAD, b"\0\0\0\0"))[0]
    except (OSError, ValueError):
        return 0


def _zero(name: str) -> object:
    t = wire.OUTPUT_FIELDS[name]
    if t.startswith("VECTOR3"):
        return (0.0, 0.0, 0.0)
    if t.startswith("VECTOR6"):
        return (0,) * 6 if "INT" in t else (0.0,) * 6
    return 0.0 if t == "DOUBLE" else (False if t == "BOOL" else 0)
