"""The `[hosts.<name>]` blocks of a lab_config file: the machines of a lab session besides the launcher's own,
each named once; a service goes to one by `host = "<name>"` in its block (none: the launcher's machine)."""

from __future__ import annotations

import hashlib

from pydantic import Field, field_validator

from lab_config.blocks import ConfigBlock, check_endpoint

#: the user name a host's agent logs in with: `host-<name>` (its services log in as themselves)
HOST_ROLE_PREFIX = "host-"


class HostSection(ConfigBlock):
    """One machine of the lab that runs a host agent (`pushlab host join`)."""

    hub_endpoint: str = Field(
        description="where this host's sessions reach the hub: one of the hub's listen endpoints as seen from that "
        "machine, e.g. tls/10.0.0.1:7448 (`[bus].remote_listen_endpoint` on the launcher's machine)"
    )
    description: str = Field(default="", max_length=200, description="what the machine is, for the status table")
    launcher_lost_timeout_s: float = Field(
        default=300.0, gt=0, le=86400,
        description="the agent keeps its services running this long without hearing the launcher (a lost link "
        "comes back), then stops them and exits",
    )  # fmt: skip
    join_timeout_s: float = Field(
        default=120.0, gt=0, le=86400, description="the agent asks to join this long before it gives up"
    )
    clock_period_s: float = Field(
        default=10.0, gt=0, le=3600, description="how often the agent measures its clock offset to the hub"
    )
    clock_exchanges_count: int = Field(
        default=16, ge=1, le=1000, description="round trips per measurement (NTP keeps the shortest quarter)"
    )

    @field_validator("hub_endpoint")
    @classmethod
    def _endpoint(cls, value: str) -> str:
        return check_endpoint(value)


def host_role(host: str) -> str:
    return f"{HOST_ROLE_PREFIX}{host}"


def lab_file_digest(text: str) -> str:
    """The digest a host agent proves it runs the hub's lab file with: SHA-256 of the file's text with line
    endings made LF (a copy edited on Windows still matches), as hex."""
    return hashlib.sha256(text.replace("\r\n", "\n").encode()).hexdigest()
