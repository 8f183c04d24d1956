"""Messages of the bus benchmark (`pushlab bench bus`)."""

from __future__ import annotations

from pydantic import Field

from protocols.messages.base import Message


class BusProbe(Message):
    """A ping or its echo: the body pads it to the payload size under test."""

    seq: int = Field(ge=0)
    body: str = ""
