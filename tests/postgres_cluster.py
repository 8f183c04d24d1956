"""A throwaway PostgreSQL cluster on loopback for tests (Debian's server binaries, run as the `postgres` user: its
initdb refuses root). Recipe and pitfalls: ../shared/reference/optuna-postgres-facts.md section 1. The server dies
with the test process (PR_SET_PDEATHSIG), so a killed test run leaves no server behind."""

from __future__ import annotations

import ctypes
import os
import pwd
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from services.runtime.service_processes import free_port

START_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 20.0


def server_binaries() -> Path | None:
    """The folder of Debian's initdb/postgres, or None when the server is not installed."""
    for version in sorted(Path("/usr/lib/postgresql").glob("*"), reverse=True):
        if (version / "bin" / "initdb").exists() and (version / "bin" / "postgres").exists():
            return version / "bin"
    return None


def unavailable_reason() -> str | None:
    if server_binaries() is None:
        return "the PostgreSQL server (Debian's postgresql package) is not installed"
    try:
        pwd.getpwnam("postgres")
    except KeyError:
        return "there is no postgres user"
    if os.geteuid() != 0:
        return "starting the server as the postgres user needs root"
    return None


def _die_with_parent() -> None:
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGINT)  # PR_SET_PDEATHSIG


@contextmanager
def postgres_cluster() -> Iterator[str]:
    """Yields a SQLAlchemy URL of a fresh cluster (trust auth, 127.0.0.1 only)."""
    host = "127.0.0.1"
    binaries = server_binaries()
    assert binaries is not None
    user = pwd.getpwnam("postgres")
    root = Path(tempfile.mkdtemp(prefix="pushlab-pg-"))
    os.chmod(root, 0o755)
    os.chown(root, user.pw_uid, user.pw_gid)
    sock = root / "sock"
    sock.mkdir()
    os.chown(sock, user.pw_uid, user.pw_gid)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PG")}
    as_postgres = {"user": user.pw_uid, "group": user.pw_gid, "extra_groups": [], "cwd": "/", "env": env}
    proc = None
    try:
        subprocess.run(
            [str(binaries / "initdb"), "-D", str(root / "data"), "-U", "postgres", "--auth=trust", "-E", "UTF8",
             "--locale=C", "--no-sync", "--no-instructions"],
            check=True, capture_output=True, timeout=60, **as_postgres,  # type: ignore[arg-type]
        )  # fmt: skip
        port = free_port()
        proc = subprocess.Popen(
            [str(binaries / "postgres"), "-D", str(root / "data"), "-c", f"listen_addresses={host}", "-p", str(port),
             "-k", str(sock), "-c", "fsync=off", "-c", "synchronous_commit=off", "-c", "full_page_writes=off"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent,
            **as_postgres,  # type: ignore[arg-type]
        )  # fmt: skip
        import psycopg2

        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                psycopg2.connect(host=host, port=port, user="postgres", dbname="postgres", connect_timeout=2).close()
                break
            except psycopg2.OperationalError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"PostgreSQL did not accept connections on {host}:{port}") from None
                time.sleep(0.05)
        yield f"postgresql+psycopg2://postgres@{host}:{port}/postgres"
    finally:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)  # fast shutdown
            try:
                proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(STOP_TIMEOUT_S)
        shutil.rmtree(root, ignore_errors=True)
