"""Which module runs each service, and where its config model and wiring live, by module name: lab_config loads
them when a lab file names a service and imports nothing of `services` itself. Imports stay lazy: resolving a
config model imports only that service's `config` module, never its simulator or SDK."""

from __future__ import annotations

import importlib
from types import ModuleType

from lab_config.service_block import ServiceConfig
from protocols.wiring import NodeWiring

#: the launcher's package (its wiring: what the launcher publishes and serves)
LAUNCHER_MODULE = "services.launcher"
#: the agent of a `[hosts]` machine (`pushlab host join`): logs in as `host-<name>`
HOST_AGENT_MODULE = "services.host_agent"
#: the remote monitor, a tool that joins the bus read-only (its wiring is drawn and allowed like a service's)
MONITOR_MODULE = "services.tools.monitor"

#: service name -> module run with `python -m`
SERVICE_MODULES: dict[str, str] = {
    "recorder": "services.recorder",
    "sim": "services.sim",
    "robot": "services.robot",
    "camera": "services.camera",
    "explorer": "services.explorer",
    "learner": "services.learner",
    "planner": "services.planner",
}


def module_for(name: str, override: str | None) -> str:
    if override:
        return override
    try:
        return SERVICE_MODULES[name]
    except KeyError:
        known = ", ".join(sorted(SERVICE_MODULES))
        raise LookupError(f"unknown service {name!r} (known: {known}); give its `module` to run another") from None


def _declaration(module: str, submodule: str, name: str) -> tuple[ModuleType, object]:
    """`name` from `<module>.<submodule>` (a service package) or from `<module>` itself."""
    target: ModuleType
    try:
        target = importlib.import_module(f"{module}.{submodule}")
    except ModuleNotFoundError as exc:
        if exc.name not in (f"{module}.{submodule}", module):
            raise
        target = importlib.import_module(module)
    return target, getattr(target, name, None)


def config_model_for(module: str) -> type[ServiceConfig]:
    """`CONFIG_MODEL` from `<module>.config` (a service package) or from `<module>` itself."""
    target, model = _declaration(module, "config", "CONFIG_MODEL")
    if not (isinstance(model, type) and issubclass(model, ServiceConfig)):
        raise LookupError(f"module {target.__name__!r} has no CONFIG_MODEL (a ServiceConfig subclass)")
    return model


def wiring_for(module: str) -> NodeWiring:
    """`WIRING` from `<module>.wiring` (a service package) or from `<module>` itself."""
    target, wiring = _declaration(module, "wiring", "WIRING")
    if not isinstance(wiring, NodeWiring):
        raise LookupError(f"module {target.__name__!r} has no WIRING (a protocols.wiring.NodeWiring)")
    return wiring
