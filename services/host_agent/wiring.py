"""What a host agent is wired to (`protocols.wiring`): it logs in as `host-<name>`, joins the launcher's session
and supervises the services placed on its machine."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="host_agent",
    summary="joins a lab session from another machine and supervises the services placed there",
    subscribes=(
        Stream(topics.HEARTBEAT, note="its services' liveness; the launcher's (silence: the link is down)"),
        Stream(topics.SERVICE_STATUS, note="the lab's other services: start order across hosts"),
        Stream(topics.JOIN_REPLY, note="the launcher's verdict on its join"),
    ),
    publishes=(
        Stream(topics.JOIN_REQUEST, "until answered", "its host, lab file digest, the services it would start"),
        Stream(topics.HOST_REPORT, "status_period_s", "its services' states, its clock offset to the hub"),
    ),
    calls=(Query(topics.HUB_CLOCK, "round trips every clock_period_s: its clock offset, NTP-style"),),
    heartbeat=False,  # its host_report is its liveness
    external=(
        External("runs", "the services placed on its host", "child processes", "they die with the agent"),
        External("writes", "`runs/<session>/hosts/<host>/logs/`", "text logs", "per service and combined"),
    ),
)
