"""ArmConnection with every call bounded in time: the ur_rtde client runs in its own process
(`ur_rtde_worker.py`) and each call waits for its answer at most a deadline.

Why a process: ur_rtde cannot be bounded from inside. Its constructors hold the GIL, a lost stream sends the
control interface into an endless "Reconnecting..." loop inside whatever call is running, and that loop ends in
a segfault (the RTDE facts sheet, section 7). A call that misses its deadline, or a worker that dies, costs the
worker: it is killed, the call raises ConnectionError saying which call and why, and the next call that needs
the arm starts a fresh worker and connects again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import select
import signal
import subprocess
import threading
import time
from typing import Any

from services.robot.arm_connection import ArmReading
from services.runtime.python_process import start_python

log = logging.getLogger("pushlab.robot.arm")


class IsolatedArm:
    def __init__(
        self,
        host: str,
        tcp_offset: list[float],
        frequency_hz: float = -1.0,
        *,
        call_timeout_s: float = 1.0,
        connect_timeout_s: float = 8.0,
        watchdog_min_frequency_hz: float = 0.0,
        watchdog_kick_hz: float = 25.0,
    ) -> None:
        """`watchdog_min_frequency_hz` > 0 arms the controller's RTDE watchdog (UR's rtde_set_watchdog, through
        ur_rtde's setWatchdog): the arm stops when this process or the worker falls silent for 1 / that. Every
        call feeds it, and while no call is under way a thread of this process asks the worker for a kick at
        `watchdog_kick_hz`: a live worker never feeds it for a robot that hangs."""
        self.host = host
        self.tcp_offset = tcp_offset
        self.frequency_hz = frequency_hz
        self.call_timeout_s = call_timeout_s
        self.connect_timeout_s = connect_timeout_s
        self.watchdog_min_frequency_hz = watchdog_min_frequency_hz
        self.watchdog_kick_hz = watchdog_kick_hz
        self._last_call_s = 0.0
        self._feeder_stop = threading.Event()
        self._lock = threading.Lock()  # one call in the pipe at a time (the arm state loop and the push worker)
        self._proc: subprocess.Popen[bytes] | None = None
        self._requests = -1
        self._replies = -1
        self._pending = b""

    @property
    def worker_pid(self) -> int | None:
        """The ur_rtde client process now (None before the first call or after it was dropped)."""
        return self._proc.pid if self._alive() and self._proc is not None else None

    # --- ArmConnection ---------------------------------------------------------------------------------
    def connect(self) -> None:
        self._call("connect", timeout_s=self.connect_timeout_s)

    def ensure_connected(self) -> None:
        """Reconnect what dropped; a missing worker is started first (the control script upload can take 5 s)."""
        self._call("ensure_connected", timeout_s=self.connect_timeout_s)

    def close(self) -> None:
        with self._lock:
            if self._alive():
                with contextlib.suppress(ConnectionError):
                    self._exchange("close", (), self.connect_timeout_s)
            self._drop_worker(kill=False)

    def read(self) -> ArmReading:
        return self._reading(self._call("read"))

    def watch(self) -> tuple[ArmReading, bool]:
        reading, done = self._call("watch")
        return self._reading(reading), bool(done)

    @staticmethod
    def _reading(v: dict[str, Any]) -> ArmReading:
        return ArmReading(
            joint_positions_rad=tuple(v["joint_positions_rad"]),
            joint_velocities_rad_s=tuple(v["joint_velocities_rad_s"]),
            tcp_pose=tuple(v["tcp_pose"]),
            robot_mode=int(v["robot_mode"]),
            safety_mode=int(v["safety_mode"]),
            protective_stop=bool(v["protective_stop"]),
            program_running=bool(v["program_running"]),
        )

    def move_l(self, pose: list[float], speed_m_s: float, accel_m_s2: float, asynchronous: bool = False) -> bool:
        return bool(self._call("move_l", [float(v) for v in pose], speed_m_s, accel_m_s2, asynchronous))

    def motion_done(self) -> bool:
        return bool(self._call("motion_done"))

    def ik_has_solution(self, pose: list[float]) -> bool:
        return bool(self._call("ik_has_solution", [float(v) for v in pose]))

    def stop(self, decel_m_s2: float) -> None:
        self._call("stop", decel_m_s2)

    def unlock_protective_stop(self) -> bool:
        return bool(self._call("unlock_protective_stop", timeout_s=self.connect_timeout_s))

    # --- the worker --------------------------------------------------------------------------------------
    def _call(self, name: str, *args: Any, timeout_s: float | None = None) -> Any:
        with self._lock:
            if not self._alive():
                died = self._proc is not None  # it ended by itself since the last call: say how
                code = self._drop_worker(kill=False) if died else None
                if name not in ("connect", "ensure_connected"):
                    if died:
                        raise ConnectionError(f"{name}: the ur_rtde client process died ({_exit_text(code)})")
                    raise ConnectionError(f"{name}: no connection to the arm at {self.host} (reconnecting)")
                self._start_worker()
            return self._exchange(name, args, self.call_timeout_s if timeout_s is None else timeout_s)

    def _exchange(self, name: str, args: tuple[Any, ...], timeout_s: float) -> Any:
        self._last_call_s = time.monotonic()
        try:
            os.write(self._requests, json.dumps({"call": name, "args": list(args)}).encode() + b"\n")
            reply = self._reply_line(time.monotonic() + timeout_s)
        except TimeoutError:
            self._drop_worker(kill=True)
            raise ConnectionError(
                f"{name}: the arm at {self.host} did not answer within {timeout_s:g} s (connection lost?)"
            ) from None
        except (EOFError, OSError):
            code = self._drop_worker(kill=True)
            raise ConnectionError(f"{name}: the ur_rtde client process died ({_exit_text(code)})") from None
        answer = json.loads(reply)
        if "error" in answer:
            raise ConnectionError(f"{name}: {answer['error']}")
        return answer["value"]

    def _reply_line(self, deadline: float) -> bytes:
        while b"\n" not in self._pending:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            ready, _, _ = select.select([self._replies], [], [], left)
            if ready:
                chunk = os.read(self._replies, 65536)
                if not chunk:
                    raise EOFError
                self._pending += chunk
        line, _, self._pending = self._pending.partition(b"\n")
        return line

    def _alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def _start_worker(self) -> None:
        self._drop_worker(kill=True)
        requests_read, self._requests = os.pipe()
        self._replies, replies_write = os.pipe()
        self._proc = start_python(
            "services.robot.ur_rtde_worker", "--host", self.host,
            "--tcp-offset", json.dumps(self.tcp_offset), "--frequency-hz", str(self.frequency_hz),
            "--watchdog-hz", str(self.watchdog_min_frequency_hz),
            "--requests-fd", str(requests_read), "--replies-fd", str(replies_write),
            stdout=None, stderr=None, pass_fds=(requests_read, replies_write),
        )  # fmt: skip
        os.close(requests_read)
        os.close(replies_write)
        self._pending = b""
        if self.watchdog_min_frequency_hz > 0:
            self._feeder_stop = threading.Event()
            threading.Thread(
                target=self._feed_watchdog, args=(self._feeder_stop,), name="arm-watchdog-feeder", daemon=True
            ).start()

    def _feed_watchdog(self, stop: threading.Event) -> None:
        """While this worker lives: a kick whenever no call went to it for a kick period (a call in progress holds
        the pipe; it kicks itself). A failed kick is left to the next call to report."""
        period_s = 1.0 / self.watchdog_kick_hz
        while not stop.wait(period_s):
            if time.monotonic() - self._last_call_s < period_s or not self._lock.acquire(timeout=period_s):
                continue
            try:
                if not stop.is_set() and self._alive():
                    self._exchange("kick_watchdog", (), self.call_timeout_s)
            except ConnectionError as exc:
                log.debug("watchdog kick: %s", exc)
            finally:
                self._lock.release()

    def _drop_worker(self, *, kill: bool) -> int | None:
        """Close the pipes and end the worker (SIGKILL when it is stuck); its exit code."""
        proc, self._proc = self._proc, None
        self._feeder_stop.set()
        for fd in (self._requests, self._replies):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._requests = self._replies = -1
        if proc is None:
            return None
        if kill and proc.poll() is None:
            log.warning("killing the ur_rtde client process (pid %d)", proc.pid)
            proc.kill()
        try:
            return proc.wait(timeout=5.0)  # closed pipes: a healthy worker exits at once
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait(timeout=5.0)


def _exit_text(code: int | None) -> str:
    if code is None:
        return "exit unknown"
    if code < 0:
        return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"
