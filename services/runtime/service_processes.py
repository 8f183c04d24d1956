"""Start lab services as their own processes and wait for them the way the launcher does (their heartbeat says
ready), for tests and benchmarks: a throwaway lab_config in a folder, a hub bus in this process, services started
one after the other and stopped in reverse. Every wait is bounded."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from lab_config import LabConfig, load_lab_config
from protocols import topics
from protocols.bus import Bus
from protocols.messages import Heartbeat
from services.runtime.bounded_wait import wait_until
from services.runtime.python_process import REPO, python_process

START_TIMEOUT_S = 60.0


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def lab_file_text(directory: Path, lab_id: str, sections: str, hub_port: int | None = None) -> str:
    """A lab_config for a throwaway lab: runs under `directory`, its hub on a free loopback port, then `sections`
    (TOML: [launcher], [cell], [services.*] ...)."""
    return (
        f'[lab]\nlab_id = "{lab_id}"\nruns_dir = "{directory / "runs"}"\n\n'
        f'[bus]\nhub_endpoint = "tcp/127.0.0.1:{hub_port or free_port()}"\nsecrets_dir = "{directory / "secrets"}"\n\n'
        f"{sections}\n"
    )


@contextlib.contextmanager
def hub_bus(lab: LabConfig, name: str = "test") -> Iterator[Bus]:
    """A bus session in this process that is the lab's hub (the launcher's hub child's role): a router on the hub
    endpoint with the lab's access control; this session's own subscriptions and queries are local to it."""
    from services.runtime.lab_access import hub_endpoints

    with Bus(lab.lab.lab_id, name, hub_endpoints(lab)) as bus:
        yield bus


@contextlib.contextmanager
def throwaway_lab(lab_id: str, sections: str, directory: Path | None = None) -> Iterator[tuple[LabConfig, Bus, Path]]:
    """Write the lab_config (in `directory`, or a temporary folder removed afterwards), open its hub bus."""
    with contextlib.ExitStack() as stack:
        folder = directory or Path(stack.enter_context(tempfile.TemporaryDirectory(prefix=f"pushlab-{lab_id}-")))
        path = folder / "lab.toml"
        path.write_text(lab_file_text(folder, lab_id, sections))
        lab = load_lab_config(path)
        yield lab, stack.enter_context(hub_bus(lab)), path


@contextlib.contextmanager
def service_process(
    config_path: Path,
    bus: Bus,
    name: str,
    log_path: Path | None = None,
    timeout_s: float = START_TIMEOUT_S,
    env: dict[str, str] | None = None,
) -> Iterator[subprocess.Popen]:
    """Run the service `name` of the lab_config at `config_path` (`python -m <its module>`); yield once its
    heartbeat says ok; on exit SIGTERM, then SIGKILL (`python_process`). Its output goes to `log_path` (or
    nowhere), `env` replaces its environment. Raises RuntimeError naming the service (and the log's tail) if it
    dies or is not ready in time."""
    lab = load_lab_config(config_path)
    module = lab.service_modules[name]
    ready = threading.Event()
    started: list[int] = []

    def on_beat(beat: Heartbeat, key: str) -> None:
        if beat.state == "ok" and beat.pid in started:
            ready.set()

    bus.subscribe(topics.HEARTBEAT, on_beat, service=name)
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(open(log_path, "wb")) if log_path is not None else subprocess.DEVNULL
        proc = stack.enter_context(
            python_process(module, "--config", str(config_path), "--service", name, cwd=REPO, env=env, stdout=out)
        )
        started.append(proc.pid)

        def died() -> str | None:
            return None if proc.poll() is None else f"exited with {proc.returncode}"

        try:
            wait_until(ready.is_set, timeout_s, f"the {name} service's first ok heartbeat", failed=died,
                       error=RuntimeError)  # fmt: skip
        except RuntimeError as exc:
            tail = log_path.read_text(errors="replace")[-3000:] if log_path is not None else ""
            raise RuntimeError(f"{exc}\n{tail}") from None
        yield proc


@contextlib.contextmanager
def service_processes(config_path: Path, bus: Bus, *names: str) -> Iterator[list[subprocess.Popen]]:
    """Start the services in order, each ready before the next; stop them in reverse."""
    with contextlib.ExitStack() as stack:
        yield [stack.enter_context(service_process(config_path, bus, n)) for n in names]


def sim_sections(
    address: str,
    real_time_factor: float,
    extra: str = "",
    controller_version: str = "3.15.8.106339",
    rtde_options: str = "",
) -> str:
    """The `[services.sim]` block of a throwaway lab: RTDE on its own loopback `address`, frames only on request;
    `extra` (TOML) goes at the end, for more sim blocks such as `[services.sim.errors]`; `rtde_options` (TOML
    lines) into `[services.sim.rtde]`."""
    return f"""
[services.sim]
real_time_factor_ratio = {real_time_factor}
[services.sim.rtde]
host = "{address}"
controller_version = "{controller_version}"
{rtde_options}
[services.sim.camera]
frame_rate_hz = 0.0
{extra}
"""
