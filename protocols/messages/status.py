"""Service liveness: what each service says of itself, and what the launcher says of each service."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.messages.base import Message
from protocols.values import Value

HealthState = Literal["starting", "ok", "degraded", "stopping"]
#: `unreachable`: its host agent's reports stopped (the machine or its link is gone); it may still run there
SupervisionState = Literal["pending", "starting", "running", "restarting", "failed", "stopped", "unreachable"]


class Heartbeat(Message):
    """Published by every service at a fixed period; a gap of a few periods means it is gone or hung."""

    service: str = Field(min_length=1)
    pid: int = Field(ge=0, le=2**22, description="a Linux pid (pid_max is at most 2^22)")
    seq: int = Field(ge=0, description="increments by one per heartbeat of this process")
    period_s: float = Field(gt=0, le=3600)
    state: HealthState = "ok"
    detail: str = ""
    rejected_count: int = Field(
        default=0, ge=0, description="payloads its bus refused since it started (undecodable messages, bad requests)"
    )


class ServiceStatus(Message):
    """The launcher's view of one supervised service."""

    service: str = Field(min_length=1)
    state: SupervisionState
    pid: int | None = Field(default=None, ge=0, le=2**22)
    restarts: int = Field(ge=0)
    last_heartbeat_age_s: float | None = Field(default=None, ge=0)
    exit_code: int | None = None
    detail: str = ""
    host: str = Field(default="", max_length=63, description="the machine that runs it (lab_config placement)")


class DeniedOperation(Value):
    """Operations of one role on one key that the hub's access control refused."""

    role: str = Field(min_length=1, max_length=120)
    operation: str = Field(min_length=1, max_length=60, description="Zenoh's name: Put, Query, ...")
    key: str = Field(min_length=1, max_length=400)
    count: int = Field(ge=1)


class HubStatus(Message):
    """The hub's view (the launcher's router child): whether access control is on and what it refused."""

    listen: tuple[str, ...] = Field(default=(), max_length=8)
    access_control: bool
    pid: int | None = Field(default=None, ge=0, le=2**22, description="the hub router process")
    running: bool = True
    restarts: int = Field(default=0, ge=0)
    denied_total: int = Field(default=0, ge=0)
    denied: tuple[DeniedOperation, ...] = Field(default=(), max_length=200, description="the largest counts")
