"""What the launcher is wired to (`protocols.wiring`): it supervises the lab's services by their heartbeats."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="launcher",
    summary="starts the lab's hub, then starts and supervises every service of a lab_config",
    subscribes=(
        Stream(topics.HEARTBEAT, note="liveness and readiness per (service, pid)"),
        Stream(topics.JOIN_REQUEST, note="a host agent asks to run the services placed on its host"),
        Stream(topics.HOST_REPORT, note="the services each host agent runs; silence: the host is lost"),
    ),
    publishes=(
        Stream(topics.SERVICE_STATUS, "status_period_s", "one per service, its host named"),
        Stream(topics.JOIN_REPLY, "per join", "accepted, or refused with the reason"),
        Stream(topics.HUB_STATUS, "status_period_s", "access control on or off, refused operations per role and key"),
    ),
    serves=(Query(topics.HUB_CLOCK, "the hub machine's wall clock: host agents measure their offset to it"),),
    external=(
        External(
            "runs",
            "the hub (`services.launcher.hub`)",
            "Zenoh router",
            "on `bus.hub_endpoint`: every session's only link",
        ),
        External("writes", "`runs/<session>/logs/`", "text logs", "per service and combined"),
    ),
)
