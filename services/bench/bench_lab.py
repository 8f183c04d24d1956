"""A throwaway lab for benchmarks that need real service processes: a lab_config in a temporary folder, a hub
bus in this process, services started as processes and awaited by heartbeat."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from lab_config import LabConfig, load_lab_config
from protocols import topics
from protocols.bus import Bus, BusEndpoints
from protocols.messages import Heartbeat
from services.bench.bus_bench import free_port

START_TIMEOUT_S = 60.0


@contextlib.contextmanager
def bench_lab(lab_id: str, service_blocks: str) -> Iterator[tuple[LabConfig, Bus, Path]]:
    """`service_blocks`: the [services.*] part of the lab_config (TOML)."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "bench.toml"
        cfg.write_text(
            f'[lab]\nlab_id = "{lab_id}"\nruns_dir = "{tmp}/runs"\n'
            f'[bus]\nhub_endpoint = "tcp/127.0.0.1:{free_port()}"\n{service_blocks}'
        )
        lab = load_lab_config(cfg)
        with Bus(lab.lab.lab_id, "bench", BusEndpoints(listen=(lab.bus.hub_endpoint,))) as bus:
            yield lab, bus, cfg


@contextlib.contextmanager
def service_processes(cfg: Path, bus: Bus, *names: str) -> Iterator[list[subprocess.Popen]]:
    """Start `services.<name>` for each name in order, each ready before the next; stop them in reverse."""
    procs: list[subprocess.Popen] = []
    try:
        for name in names:
            ready = threading.Event()

            def on_beat(beat: Heartbeat, key: str, ready: threading.Event = ready) -> None:
                if beat.state == "ok":
                    ready.set()

            bus.subscribe(topics.HEARTBEAT, on_beat, service=name)
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-m", f"services.{name}", "--config", str(cfg)],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
            if not ready.wait(START_TIMEOUT_S):
                raise RuntimeError(f"the {name} service did not start within {START_TIMEOUT_S:g} s")
        yield procs
    finally:
        for proc in reversed(procs):
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
