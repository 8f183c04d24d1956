"""What the launcher is wired to (`protocols.wiring`): it supervises the lab's services by their heartbeats."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Stream

WIRING = NodeWiring(
    service="launcher",
    summary="starts the lab's hub, then starts and supervises every service of a lab_config",
    subscribes=(Stream(topics.HEARTBEAT, note="liveness and readiness per (service, pid)"),),
    publishes=(
        Stream(topics.SERVICE_STATUS, "status_period_s", "one per service"),
        Stream(topics.HUB_STATUS, "status_period_s", "access control on or off, refused operations per role and key"),
    ),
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
