"""What every service process shares: CLI arguments, its bus session, its heartbeat, a stop signal."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

from lab_config import DEFAULT_CONFIG, LabConfig, LabConfigError, load_lab_config
from lab_config.service_block import ServiceConfig
from protocols import topics
from protocols.bus import Bus, BusEndpoints, BusError
from protocols.messages import Heartbeat, LogEvent
from protocols.messages.event import EventLevel
from protocols.messages.status import HealthState
from protocols.wiring import NodeWiring
from services.runtime.lab_access import client_endpoints
from services.runtime.lab_session import LabSession, current_session
from services.runtime.stop_signals import stop_on_signals
from services.runtime.thread_priority import set_thread_nice

log = logging.getLogger("pushlab.service")

_LOG_LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}
#: how long a starting service retries its hub before it gives up (and the launcher restarts it)
HUB_WAIT_S = 5.0


def service_endpoints(lab: LabConfig, name: str) -> BusEndpoints:
    """A service is a client of the lab's hub, logged in as itself: it never listens, so nothing reaches it but
    through the hub's access control (a farm's router gets the lab's traffic from the hub)."""
    return client_endpoints(lab, name)


class ServiceNode:
    """A running service: bus session, heartbeat thread and the stop event its main loop waits on."""

    def __init__(
        self, name: str, lab: LabConfig, config: ServiceConfig, session: LabSession, wiring: NodeWiring | None
    ) -> None:
        self.name = name
        self.lab = lab
        self.config = config
        self.session = session
        self.wiring = wiring
        self.stop = threading.Event()
        self.bus = Bus(lab.lab.lab_id, name, service_endpoints(lab, name), wiring=wiring)
        self._health: HealthState = "starting"
        self._detail = ""
        self._seq = 0
        self.rejection_counts: list[Callable[[], int]] = []
        self._beat = threading.Thread(target=self._heartbeat_loop, name="heartbeat", daemon=True)

    def __enter__(self) -> ServiceNode:
        self.bus.open(retry_for_s=HUB_WAIT_S)  # a client needs its hub: the launcher starts it first
        self._beat.start()
        return self

    def ready(self, detail: str = "") -> None:
        """Say the service is set up (subscribed, serving): the launcher starts the next one after this."""
        self.set_health("ok", detail)

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self._beat.join(timeout=2.0)
        self._publish_heartbeat("stopping")
        self.bus.close()

    def count_rejections(self, count: Callable[[], int]) -> None:
        """Add a source of refused input beyond the bus (the sim's RTDE server) to the heartbeat's rejected_count."""
        self.rejection_counts.append(count)

    def set_health(self, state: HealthState, detail: str = "") -> None:
        self._health, self._detail = state, detail

    def event(self, level: EventLevel, event: str, message: str = "", **fields: Any) -> None:
        """On the bus (`<service>/event`) and in the service's own log: an event published while its link is down
        is still in the log file of its machine."""
        log.log(_LOG_LEVELS.get(level, logging.INFO), "event %s: %s", event, message)
        self.bus.publish(
            topics.EVENT,
            LogEvent(
                service=self.name,
                level=level,
                event=event,
                message=message,
                fields={k: str(v) for k, v in fields.items()},
            ),
        )

    def _heartbeat_loop(self) -> None:
        period = self.config.heartbeat_period_s
        while True:
            self._publish_heartbeat(self._health)
            if self.stop.wait(period):
                return

    def _publish_heartbeat(self, state: HealthState) -> None:
        beat = Heartbeat(
            service=self.name,
            pid=os.getpid(),
            seq=self._seq,
            period_s=self.config.heartbeat_period_s,
            state=state,
            detail=self._detail,
            rejected_count=sum(self.bus.rejected.values()) + sum(count() for count in self.rejection_counts),
        )
        self._seq += 1
        try:
            self.bus.publish(topics.HEARTBEAT, beat)
        except Exception as exc:  # the session may be closing under us
            log.debug("heartbeat not sent: %s", exc)


def service_main(
    default_name: str,
    body: Callable[[ServiceNode], None],
    wiring: NodeWiring,
    argv: Sequence[str] | None = None,
    description: str = "",
) -> int:
    """Parse the common CLI, load the lab_config, run `body(node)` until SIGTERM/SIGINT; return exit code. The
    node's bus allows only what `wiring` declares."""
    parser = argparse.ArgumentParser(prog=f"python -m services.{default_name}", description=description)
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: %(default)s)")
    parser.add_argument("--service", default=default_name, help="name of this service in the lab_config")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        lab = load_lab_config(args.config)
    except LabConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.service not in lab.services:
        print(f"error: {args.config}: no [services.{args.service}] block", file=sys.stderr)
        return 2
    set_thread_nice(lab.services[args.service].process_nice, f"the {args.service} service")  # before any thread
    node = ServiceNode(args.service, lab, lab.services[args.service], current_session(lab), wiring)

    def on_signal(signum: int) -> None:
        log.info("%s: got %s, stopping", args.service, signal.Signals(signum).name)

    stop_on_signals(node.stop, on_signal=on_signal)
    try:
        with node:
            body(node)
    except BusError as exc:
        print(f"error: {args.service}: {exc}", file=sys.stderr)
        return 1
    return 0
