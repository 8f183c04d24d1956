"""A lab across machines: a host agent joins the launcher's session, reports the services it runs, and measures
its clock against the hub's."""

from __future__ import annotations

from pydantic import Field

from protocols.keys import _NAME as _KEY_NAME
from protocols.messages.base import MAX_CLOCK_OFFSET_NS, Message
from protocols.messages.status import ServiceStatus

_NAME = _KEY_NAME.pattern


class JoinRequest(Message):
    """A host agent asks to run its part of the lab: its host name, the digest of its lab file, what it will run."""

    host: str = Field(pattern=_NAME, max_length=63)
    lab_digest: str = Field(pattern=r"^[0-9a-f]{64}$", description="SHA-256 of its lab file (lab_file_digest)")
    agent_pid: int = Field(ge=0, le=2**22)
    services: tuple[str, ...] = Field(default=(), max_length=64, description="the services it would start")


class JoinReply(Message):
    """The launcher's verdict on the join of one agent (`host`, `agent_pid`), published for every join it hears."""

    host: str = Field(pattern=_NAME, max_length=63)
    agent_pid: int = Field(ge=0, le=2**22)
    accepted: bool
    reason: str = Field(default="", max_length=2000, description="why it was refused, or what it joined")
    session_id: str = Field(default="", max_length=200, description="the launcher's session (log folder name)")
    services: tuple[str, ...] = Field(default=(), max_length=64, description="what the lab file places on it")


class HostReport(Message):
    """A host agent's view of its machine, every status period: the services it supervises, its clock offset."""

    host: str = Field(pattern=_NAME, max_length=63)
    agent_pid: int = Field(ge=0, le=2**22)
    seq: int = Field(ge=0, description="increments by one per report of this agent")
    statuses: tuple[ServiceStatus, ...] = Field(default=(), max_length=64)
    clock_offset_ns: float | None = Field(
        default=None, ge=-MAX_CLOCK_OFFSET_NS, le=MAX_CLOCK_OFFSET_NS,
        description="its wall clock minus the hub's (NTP estimate)",
    )  # fmt: skip
    clock_error_bound_ns: float | None = Field(
        default=None, ge=0, le=MAX_CLOCK_OFFSET_NS, description="the true offset lies within this"
    )
    hub_silent_s: float = Field(default=0.0, ge=0, description="how long it has not heard the launcher")
    link_losses: int = Field(default=0, ge=0, description="times it lost the launcher and found it again")


class ClockRequest(Message):
    sent_ns: int = Field(ge=0, description="t0: the host's wall clock when it sent this")


class ClockReply(Message):
    sent_ns: int = Field(ge=0, description="t0, echoed")
    hub_received_ns: int = Field(ge=0, description="t1: the hub's wall clock when the request arrived")
    hub_sent_ns: int = Field(ge=0, description="t2: the hub's wall clock when this reply left")
