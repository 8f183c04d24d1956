"""Sim + robot + camera as separate processes for integration tests."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path

from services.runtime.service_processes import service_process
from tests.sim_process import SimProcess, running_sim


@contextlib.contextmanager
def lab_service(sim: SimProcess, name: str, block: str) -> Iterator[subprocess.Popen]:
    """Start service `name` beside the sim, its `[services.<name>]` block added to the sim's lab_config (a
    restarted service reuses the block it got the first time)."""
    cfg = Path(sim.lab.source)
    text = cfg.read_text()
    if f"[services.{name}]" not in text:
        cfg.write_text(text + f"\n[services.{name}]\n{block}\n")
    with service_process(cfg, sim.bus, name, cfg.parent / f"{name}.log") as proc:
        yield proc


@contextlib.contextmanager
def running_cell(
    directory: Path, address: str, sim_extra: str = "", camera_block: str = "", real_time_factor: float = 3.0
) -> Iterator[SimProcess]:
    """The sim with a robot and a camera service beside it."""
    with (
        running_sim(directory, address, extra=sim_extra, real_time_factor=real_time_factor) as sim,
        lab_service(sim, "robot", f'arm_host = "{address}"'),
        lab_service(sim, "camera", camera_block),
    ):
        yield sim
