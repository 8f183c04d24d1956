"""Sim + robot + camera as separate processes for integration tests and benchmarks."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path

from protocols import topics
from tests.conftest import PYTHON, REPO, stop_process, wait_for
from tests.sim_process import SimProcess, running_sim


@contextlib.contextmanager
def service_process(sim: SimProcess, name: str, block: str) -> Iterator[subprocess.Popen]:
    cfg = Path(sim.lab.source)
    text = cfg.read_text()
    if f"[services.{name}]" not in text:  # a restarted service reuses its block
        cfg.write_text(text + f"\n[services.{name}]\n{block}\n")
    ready: list[int] = []
    sim.bus.subscribe(topics.HEARTBEAT, lambda m, k: ready.append(m.pid) if m.state == "ok" else None, service=name)
    log = open(cfg.parent / f"{name}.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [PYTHON, "-m", f"services.{name}", "--config", str(cfg)], cwd=REPO, stdout=log, stderr=subprocess.STDOUT
    )
    try:
        wait_for(lambda: proc.pid in ready or proc.poll() is not None, 60, f"the {name} service to be ready")
        assert proc.poll() is None, (cfg.parent / f"{name}.log").read_text()
        yield proc
    finally:
        stop_process(proc)
        log.close()


@contextlib.contextmanager
def running_cell(
    directory: Path, address: str, sim_extra: str = "", camera_block: str = "", real_time_factor: float = 3.0
) -> Iterator[SimProcess]:
    """The sim with a robot and (unless camera_block is None) a camera service beside it."""
    with (
        running_sim(directory, address, extra=sim_extra, real_time_factor=real_time_factor) as sim,
        service_process(sim, "robot", f'arm_host = "{address}"'),
        service_process(sim, "camera", camera_block),
    ):
        yield sim
