"""The process that holds the ur_rtde client: `python -m services.robot.ur_rtde_worker ...`, started and killed
by `IsolatedArm`. It answers one JSON request line at a time on its request pipe with one JSON reply line on its
reply pipe (stdout stays ur_rtde's own chatter, which the robot's log keeps). It exits when the request pipe closes
(the robot went away) or on SIGTERM.

With the controller's RTDE watchdog armed (`--watchdog-hz`), every request kicks it, and nothing else does: the
worker has no clock of its own, so a robot service that hangs (or dies) leaves the watchdog unfed and the arm
stops within its period, and so does a worker that hangs. The robot sends `kick_watchdog` requests while idle."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
from typing import Any

from services.robot.ur_rtde_arm import UrRtdeArm

#: the ArmConnection methods the robot may call through the pipe
CALLS = frozenset(
    {"connect", "close", "ensure_connected", "read", "move_l", "motion_done", "watch", "ik_has_solution", "stop",
     "unlock_protective_stop", "kick_watchdog"}
)  # fmt: skip


def answer(arm: UrRtdeArm, line: bytes) -> dict[str, Any]:
    """One reply for one request line: {"value": ...} or {"error": "..."}; never raises."""
    try:
        request = json.loads(line)
        call = request["call"]
        if call not in CALLS:
            return {"error": f"no such arm call {call!r}"}
        if call not in ("connect", "close", "kick_watchdog"):
            with contextlib.suppress(RuntimeError):  # a lost link: the call itself says so
                arm.kick_watchdog()  # the robot is alive: it asked for something
        value = getattr(arm, call)(*request.get("args", []))
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = dataclasses.asdict(value)
        elif call == "watch":
            value = [dataclasses.asdict(value[0]), value[1]]
        return {"value": value}
    except (ConnectionError, RuntimeError, AssertionError) as exc:  # ur_rtde reports a lost link as RuntimeError
        return {"error": str(exc) or type(exc).__name__}
    except Exception as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}


def serve(arm: UrRtdeArm, requests_fd: int, replies_fd: int) -> None:
    with os.fdopen(requests_fd, "rb") as requests, os.fdopen(replies_fd, "wb", buffering=0) as replies:
        for line in requests:  # EOF: the robot closed the pipe or died
            replies.write(json.dumps(answer(arm, line)).encode() + b"\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", required=True)
    parser.add_argument("--tcp-offset", required=True, help="JSON list of 6 numbers")
    parser.add_argument("--frequency-hz", type=float, default=-1.0)
    parser.add_argument("--watchdog-hz", type=float, default=0.0, help="arm the RTDE watchdog at this rate (0: off)")
    parser.add_argument("--requests-fd", type=int, required=True)
    parser.add_argument("--replies-fd", type=int, required=True)
    args = parser.parse_args(argv)
    arm = UrRtdeArm(args.host, [float(v) for v in json.loads(args.tcp_offset)], args.frequency_hz, args.watchdog_hz)
    with contextlib.suppress(BrokenPipeError):  # the robot stopped reading: it is gone
        serve(arm, args.requests_fd, args.replies_fd)
    return 0


if __name__ == "__main__":
    sys.exit(main())
