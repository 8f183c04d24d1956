"""What a UR controller does with the bytes one client sends to its RTDE port (30004), from UR's RTDE guide: the
judge of `pushlab bench fuzz`'s mutated packets. Pure logic, written from the protocol, not from the sim's server.

Per framed packet the controller either answers with a packet of the request's type (protocol version 'V',
controller version 'v', output setup 'O', input setup 'I', start 'S', pause 'P'), says nothing (a data package
'U' for a recipe it knows, a text message 'M'), or closes the connection: a framing it cannot follow (a size
smaller than the header, an unknown type: RTDE has no packet marker to resynchronise on), setup names that are
not ASCII, an output setup without its frequency, a data package for a recipe it never set up or too short for
it. Which input recipes exist depends on the controller's answers (a register another client holds is IN_USE),
so the oracle learns them from the replies it is shown."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from protocols import rtde_wire as wire

#: request types and the length of their reply's payload (None: any)
REPLIES: dict[int, int | None] = {
    wire.REQUEST_PROTOCOL_VERSION: 1,
    wire.GET_URCONTROL_VERSION: 16,
    wire.CONTROL_PACKAGE_SETUP_OUTPUTS: None,
    wire.CONTROL_PACKAGE_SETUP_INPUTS: None,
    wire.CONTROL_PACKAGE_START: 1,
    wire.CONTROL_PACKAGE_PAUSE: 1,
}


@dataclass(frozen=True)
class Expected:
    """What the controller must do with one framed packet: answer with `reply` (a type), close, or nothing."""

    reply: int | None = None
    close: str = ""  # why it must close; empty: it must not
    accepted: bool | None = None  # for a reply with a status byte: whether it must say yes (None: not judged)
    names: tuple[str, ...] = ()  # an input setup's names (the recipe learnt from its reply)

    @property
    def silent(self) -> bool:
        return self.reply is None and not self.close


@dataclass
class RtdeOracle:
    """One connection's expectations, fed the bytes the client sends, in order."""

    reader: wire.PacketReader = field(default_factory=wire.PacketReader)
    input_recipes: dict[int, wire.Recipe] = field(default_factory=dict)
    output_set: bool = False
    closed: bool = False

    def feed(self, data: bytes) -> list[Expected]:
        """The expectations of every packet these bytes complete; after a close, nothing more."""
        if self.closed:
            return []
        out: list[Expected] = []
        try:
            for kind, payload in self.reader.feed(data):
                expected = self._expect(kind, payload)
                out.append(expected)
                if expected.close:
                    self.closed = True
                    return out
        except wire.RtdeProtocolError as exc:
            self.closed = True
            out.append(Expected(close=f"framing: {exc}"))
        return out

    def learn(self, asked: Expected, reply_payload: bytes) -> None:
        """The controller's answer to a setup: an input recipe it accepted exists from now on."""
        if asked.reply == wire.CONTROL_PACKAGE_SETUP_INPUTS and reply_payload and reply_payload[0] > 0:
            types = tuple(wire.field_type(n, "input") or "NOT_FOUND" for n in asked.names)
            if "NOT_FOUND" not in types:
                self.input_recipes[reply_payload[0]] = wire.Recipe(reply_payload[0], asked.names, types)
        if asked.reply == wire.CONTROL_PACKAGE_SETUP_OUTPUTS and reply_payload and reply_payload[0] > 0:
            self.output_set = True

    def _expect(self, kind: int, payload: bytes) -> Expected:
        if kind == wire.REQUEST_PROTOCOL_VERSION:
            ok = len(payload) >= 2 and struct.unpack_from(">H", payload)[0] in (1, 2)
            return Expected(reply=kind, accepted=ok)
        if kind in (wire.GET_URCONTROL_VERSION, wire.CONTROL_PACKAGE_PAUSE):
            return Expected(reply=kind)
        if kind == wire.CONTROL_PACKAGE_START:
            return Expected(reply=kind, accepted=self.output_set or bool(self.input_recipes))
        if kind == wire.CONTROL_PACKAGE_SETUP_OUTPUTS:
            if len(payload) < 8:
                return Expected(close="an output setup without its frequency")
            names = _names(payload[8:])
            if names is None:
                return Expected(close="setup names that are not ASCII")
            known = bool(names) and all(wire.field_type(n, "output") for n in names)
            return Expected(reply=kind, accepted=known)
        if kind == wire.CONTROL_PACKAGE_SETUP_INPUTS:
            names = _names(payload)
            if names is None:
                return Expected(close="setup names that are not ASCII")
            known = bool(names) and all(wire.field_type(n, "input") for n in names)
            # a known set may still be refused (IN_USE by another client): not judged, learnt from the reply
            return Expected(reply=kind, accepted=None if known else False, names=tuple(names))
        if kind == wire.DATA_PACKAGE:
            if not payload:
                return Expected(close="an empty data package")
            recipe = self.input_recipes.get(payload[0])
            if recipe is None:
                return Expected(close=f"a data package for input recipe {payload[0]}, never set up")
            if len(payload) - 1 < recipe.struct.size:
                return Expected(close=f"a data package too short for recipe {payload[0]}")
            return Expected()
        return Expected()  # a text message from the client: nothing to answer


def _names(payload: bytes) -> list[str] | None:
    try:
        return [n for n in payload.decode("ascii").split(",") if n]
    except UnicodeDecodeError:
        return None


def dashboard_reply(line: bytes) -> str:
    """What UR's dashboard server answers a line that is no command: it echoes what it could not understand."""
    return f"could not understand: '{line.decode(errors='replace').strip()}'"
