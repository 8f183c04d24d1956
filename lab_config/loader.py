"""Read and validate a lab session file; a broken file raises LabConfigError naming file, field, problem."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from lab_config.cell import CellConfig
from lab_config.hosts_block import HostSection, lab_file_digest
from lab_config.launcher_block import LauncherConfig
from lab_config.schema import BusSection, FarmSection, LabConfig, LabSection
from lab_config.service_block import ServiceConfig
from lab_config.service_registry import config_model_for, module_for
from protocols.keys import _NAME

T = TypeVar("T", bound=BaseModel)
_HOST_NAME = re.compile(_NAME.pattern)

DEFAULT_CONFIG = Path(__file__).with_name("default.toml")
_SECTIONS = {"lab", "bus", "cell", "launcher", "farm", "hosts", "services"}


class LabConfigError(ValueError):
    """A lab_config file that cannot be used. The message is meant for the user, without a traceback."""


def load_lab_config(path: str | Path = DEFAULT_CONFIG) -> LabConfig:
    path = Path(path)
    try:
        text = path.read_text()
        raw = tomllib.loads(text)
    except FileNotFoundError:
        raise LabConfigError(f"{path}: no such lab_config file") from None
    except tomllib.TOMLDecodeError as exc:
        raise LabConfigError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LabConfigError(f"{path}: cannot read: {exc}") from None
    return parse_lab_config(raw, source=str(path), digest=lab_file_digest(text))


def parse_lab_config(raw: dict[str, Any], *, source: str, digest: str = "") -> LabConfig:
    unknown = sorted(set(raw) - _SECTIONS)
    if unknown:
        raise LabConfigError(f"{source}: unknown section [{unknown[0]}] (sections: {', '.join(sorted(_SECTIONS))})")
    if "lab" not in raw:
        raise LabConfigError(f"{source}: missing section [lab] (it needs at least lab_id)")
    lab = _validate(LabSection, raw["lab"], source, "lab")
    bus = _validate(BusSection, raw.get("bus", {}), source, "bus")
    cell = _validate(CellConfig, raw.get("cell", {}), source, "cell")
    launcher = _validate(LauncherConfig, raw.get("launcher", {}), source, "launcher")
    farm = _validate(FarmSection, raw.get("farm", {}), source, "farm")
    hosts = _hosts(raw.get("hosts", {}), source, launcher)
    blocks = raw.get("services", {})
    if not isinstance(blocks, dict):
        raise LabConfigError(f"{source}: services: must be a table of [services.<name>] blocks")
    services: dict[str, ServiceConfig] = {}
    modules: dict[str, str] = {}
    for name, block in blocks.items():
        where = f"services.{name}"
        if not isinstance(block, dict):
            raise LabConfigError(f"{source}: {where}: must be a table")
        try:
            module = module_for(name, block.get("module"))
            model = config_model_for(module)
        except (LookupError, ImportError) as exc:
            raise LabConfigError(f"{source}: {where}: {exc}") from None
        services[name] = _validate(model, block, source, where)
        modules[name] = module
    _check_together(source, cell, launcher, services)
    _check_placement(source, launcher, hosts, services)
    return LabConfig(
        source=source,
        lab=lab,
        bus=bus,
        cell=cell,
        launcher=launcher,
        farm=farm,
        hosts=hosts,
        services=services,
        service_modules=modules,
        digest=digest,
    )


def _hosts(blocks: Any, source: str, launcher: LauncherConfig) -> dict[str, HostSection]:
    if not isinstance(blocks, dict):
        raise LabConfigError(f"{source}: hosts: must be a table of [hosts.<name>] blocks")
    hosts: dict[str, HostSection] = {}
    for name, block in blocks.items():
        if not _HOST_NAME.match(name):
            raise LabConfigError(f"{source}: hosts.{name}: a host name is lower-case letters, digits, _ and -")
        if name == launcher.host_name:
            raise LabConfigError(
                f"{source}: hosts.{name}: is the launcher's own machine (launcher.host_name): it needs no block"
            )
        hosts[name] = _validate(HostSection, block, source, f"hosts.{name}")
    return hosts


def _check_placement(
    source: str, launcher: LauncherConfig, hosts: dict[str, HostSection], services: dict[str, ServiceConfig]
) -> None:
    """Every service's `host` is the launcher's machine or one of `[hosts]`."""
    for name, block in services.items():
        if block.host is not None and block.host != launcher.host_name and block.host not in hosts:
            known = ", ".join([launcher.host_name, *hosts])
            raise LabConfigError(f"{source}: services.{name}.host: no host {block.host!r} (hosts: {known})")


#: a service is declared hung after this many missed heartbeats at the least
MIN_MISSED_HEARTBEATS = 3


def _check_together(
    source: str, cell: CellConfig, launcher: LauncherConfig, services: dict[str, ServiceConfig]
) -> None:
    """What only makes sense across blocks: heartbeat timing, each service against the cell."""
    for name, block in services.items():
        if block.enabled and launcher.heartbeat_timeout_s < MIN_MISSED_HEARTBEATS * block.heartbeat_period_s:
            raise LabConfigError(
                f"{source}: launcher.heartbeat_timeout_s: {launcher.heartbeat_timeout_s:g} s is less than "
                f"{MIN_MISSED_HEARTBEATS} heartbeat periods of services.{name} "
                f"({block.heartbeat_period_s:g} s each): the launcher would kill it as hung"
            )
        for field, problem in block.problems_with_cell(cell):
            raise LabConfigError(f"{source}: services.{name}.{field}: {problem} (the [cell] block)")


def _validate(model: type[T], data: Any, source: str, where: str) -> T:
    """Validate strictly as TOML gives it: no strings for numbers or booleans, finite numbers only."""
    try:
        text = json.dumps(data, allow_nan=True)
    except (TypeError, ValueError) as exc:  # TOML dates and times have no place in a lab_config
        raise LabConfigError(f"{source}: {where}: {exc}") from None
    try:
        return model.model_validate_json(text, strict=True)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join([where, *(str(p) for p in err["loc"])])
        # a whole block's check names its own values: quoting the block's table would only repeat them
        quoted = err["type"] not in ("missing", "extra_forbidden") and not isinstance(err["input"], dict)
        got = f" (got {err['input']!r})" if quoted else ""
        problem = "unknown field" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        more = f"; and {exc.error_count() - 1} more problem(s)" if exc.error_count() > 1 else ""
        raise LabConfigError(f"{source}: {field}: {problem}{got}{more}") from None
