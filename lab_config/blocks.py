"""The base of every lab_config block, and the checks of hosts and endpoints that blocks share."""

from __future__ import annotations

import ipaddress
import re

from pydantic import BaseModel, ConfigDict

#: an RFC 1123 host name (letters, digits, hyphens; dot-separated labels of 1-63 characters)
_HOST_NAME = re.compile(
    r"^(?=.{1,253}$)([A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)(\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic)/(.+):(\d{1,5})$")


class ConfigBlock(BaseModel):
    """A block of a lab_config file: no unknown fields, frozen, finite numbers only. The loader validates files
    strictly (no "no" for false, no "7" for 7)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def check_host(value: str) -> str:
    """An IP address or a host name, else ValueError naming it."""
    try:
        ipaddress.ip_address(value)
        return value
    except ValueError:
        pass
    if not _HOST_NAME.match(value):
        raise ValueError(f"{value!r} is neither an IP address nor a host name")
    return value


def check_endpoint(value: str) -> str:
    """A Zenoh endpoint `<tcp|udp|tls|quic>/<host>:<port 1-65535>`, else ValueError naming what is wrong."""
    m = _ENDPOINT.match(value)
    if m is None:
        raise ValueError(f"{value!r} is not an endpoint like tcp/127.0.0.1:7447")
    host, port = m.group(2).strip("[]"), int(m.group(3))
    check_host(host)
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} of {value!r} is not in 1-65535")
    return value
