"""The shape of a lab session file: `[lab]`, `[bus]`, `[cell]`, `[launcher]` and one `[services.<name>]` each."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lab_config.blocks import ConfigBlock, check_endpoint
from lab_config.cell import CellConfig
from lab_config.hosts_block import HostSection
from lab_config.launcher_block import LauncherConfig
from lab_config.service_block import ServiceConfig
from protocols.keys import _NAME


class LabSection(ConfigBlock):
    lab_id: str = Field(pattern=_NAME.pattern, description="second chunk of every key: pushlab/<lab_id>/...")
    runs_dir: str = Field(default="runs", min_length=1, description="session folders (logs, MCAP), relative to the cwd")


class BusSection(ConfigBlock):
    hub_endpoint: str = Field(
        default="tcp/127.0.0.1:7447", description="the launcher listens here; services and monitors connect here"
    )
    remote_listen_endpoint: str | None = Field(
        default=None, description="extra endpoint for remote monitors (e.g. tls/0.0.0.0:7448); off by default"
    )
    access_control: bool = Field(
        default=True,
        description="the hub is a Zenoh router with default deny and an allow-list per role; every session logs in "
        "with its role's password (off: an open bus, for tests that stand in their own hub)",
    )
    secrets_dir: str = Field(
        default="runs/secrets", min_length=1, description="the lab's CA, certificates and passwords: <dir>/<lab_id>"
    )
    tls_client_certificates: bool | None = Field(
        default=None,
        description="mTLS: a tls/ client must present a certificate the lab's CA signed (`pushlab keys --export` "
        "writes one into every credential); unset: required when the lab has [hosts] (a stolen password alone "
        "must not make a host)",
    )

    @field_validator("hub_endpoint", "remote_listen_endpoint")
    @classmethod
    def _endpoint(cls, value: str | None) -> str | None:
        return None if value is None else check_endpoint(value)


class FarmSection(ConfigBlock):
    """Several simulated robots exploring into one dataset (`pushlab explore`): robot i runs its own lab (lab id
    `<lab_id>-r<i>`, hub port + i) with its sim on its own loopback address (the ur_rtde ports are fixed)."""

    robots_count: int = Field(default=1, ge=1, le=32, description="sim + robot + camera + explorer per robot")
    first_robot_address: str = Field(default="127.0.0.2", description="robot i binds this address + i")
    router_endpoint: str | None = Field(
        default=None,
        description="a Zenoh router the robots' hubs connect to (robots on several machines meet there); off by "
        "default: on one machine each robot's lab is complete on its own hub",
    )

    @field_validator("first_robot_address")
    @classmethod
    def _address(cls, value: str) -> str:
        import ipaddress

        try:
            ipaddress.IPv4Address(value)
        except ValueError:
            raise ValueError(f"{value!r} is not an IPv4 address") from None
        return value

    @field_validator("router_endpoint")
    @classmethod
    def _router(cls, value: str | None) -> str | None:
        return None if value is None else check_endpoint(value)


class LabConfig(BaseModel):
    """A validated lab session file. `services` keeps file order: that is the start order."""

    model_config = ConfigDict(frozen=True)

    source: str = Field(description="path the file was read from")
    lab: LabSection
    bus: BusSection = BusSection()
    cell: CellConfig = CellConfig()
    launcher: LauncherConfig = LauncherConfig()
    farm: FarmSection = FarmSection()
    hosts: dict[str, HostSection] = Field(default_factory=dict, description="machines beyond the launcher's")
    services: dict[str, ServiceConfig]
    service_modules: dict[str, str]

    #: digest of the file's text (`hosts_block.lab_file_digest`): what a host agent must match to join
    digest: str = ""

    def enabled_services(self) -> list[str]:
        return [name for name, block in self.services.items() if block.enabled]

    def host_of(self, service: str) -> str:
        """The machine that runs `service`: its `host`, else the launcher's."""
        return self.services[service].host or self.launcher.host_name

    def services_on(self, host: str) -> list[str]:
        """The enabled services placed on `host`, in start order."""
        return [name for name in self.enabled_services() if self.host_of(name) == host]
