"""Log lines and lab events worth keeping in the session log."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.messages.base import Message

EventLevel = Literal["debug", "info", "warning", "error"]


class LogEvent(Message):
    """Something a service wants the lab (and the session log) to know."""

    service: str = Field(min_length=1)
    level: EventLevel
    event: str = Field(min_length=1, description="short machine-readable name, e.g. push_started")
    message: str = ""
    fields: dict[str, str] = Field(default_factory=dict)
