"""What the monitor is wired to (`protocols.wiring`): it only subscribes."""

from protocols.wiring import NodeWiring

WIRING = NodeWiring(
    service="monitor",
    summary="live read-only view of a running lab, as a Zenoh client (works from another machine)",
    subscribes_everything=True,
    heartbeat=False,
)
