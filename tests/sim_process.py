"""The simulated cell as its own process for integration tests: its own loopback address for the RTDE ports, a
hub bus in the test process, ready when its heartbeat says so (`services.runtime.service_processes`)."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lab_config import LabConfig
from protocols.bus import Bus
from services.runtime.service_processes import service_process, sim_sections, throwaway_lab


@dataclass
class SimProcess:
    address: str
    lab: LabConfig
    bus: Bus
    proc: subprocess.Popen
    log_path: Path


@contextlib.contextmanager
def running_sim(
    directory: Path,
    address: str,
    extra: str = "",
    real_time_factor: float = 2.0,
    controller_version: str = "3.15.8.106339",
    cell: str = "",
    rtde_options: str = "",
) -> Iterator[SimProcess]:
    """A sim process on `address`; `extra` (TOML: more [services.sim.*] blocks) after its block, `cell` before,
    `rtde_options` (TOML lines) in its [services.sim.rtde] block."""
    sections = cell + sim_sections(address, real_time_factor, extra, controller_version, rtde_options)
    log_path = directory / "sim.log"
    with (
        throwaway_lab("simtest", sections, directory) as (lab, bus, config_path),
        service_process(config_path, bus, "sim", log_path) as proc,
    ):
        yield SimProcess(address, lab, bus, proc, log_path)


@contextlib.contextmanager
def ur_rtde_clients(address: str, tcp_offset: list[float] | None = None) -> Iterator[tuple[object, object]]:
    """The unmodified ur_rtde receive and control interfaces on `address` (the TCP set if given), closed after."""
    import rtde_control
    import rtde_receive

    receive = rtde_receive.RTDEReceiveInterface(address)
    control = rtde_control.RTDEControlInterface(address)
    try:
        if tcp_offset is not None:
            assert control.setTcp(tcp_offset)
        yield receive, control
    finally:
        control.stopScript()
        control.disconnect()
        receive.disconnect()


def sim_and_client_fixtures(address: str, tcp_offset: list[float]):
    """Module-scoped `sim` (a sim process on `address`) and `clients` (ur_rtde receive + control) fixtures:
    `sim, clients = sim_and_client_fixtures(ADDRESS, TOOL)` at a test module's top."""
    import pytest

    @pytest.fixture(scope="module")
    def sim(tmp_path_factory):
        with running_sim(tmp_path_factory.mktemp("sim"), address) as process:
            yield process

    @pytest.fixture(scope="module")
    def clients(sim):
        with ur_rtde_clients(address, tcp_offset) as both:
            yield both

    return sim, clients
