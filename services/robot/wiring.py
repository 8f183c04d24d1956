"""What the robot controller is wired to (`protocols.wiring`)."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="robot",
    summary="drives the arm through ur_rtde: thesis 4.1.1 pushes on request",
    publishes=(
        Stream(topics.ARM_STATE, "arm_state_rate_hz", "base frame"),
        Stream(
            topics.EVENT,
            "per push",
            "`push_started`, `push_contact` (the snapshot-2 moment), `push_finished`, `push_failed`, "
            "`view_not_cleared`, `parked`, `park_failed`, `protective_stop`, `arm_lost`, `arm_back`",
        ),
    ),
    serves=(
        Query(topics.EXECUTE_PUSH, "one push at a time; refusals say why; ends where the arm cannot hide the box"),
        Query(topics.PARK_ARM, "to the park point beside the base (a retry when the box was not seen)"),
    ),
    calls=(Query(topics.RENDER_FRAME, "camera triggers at Start and at contact when a push asks for snapshots"),),
    external=(External("connects (TCP)", "`<arm_host>`: 30004, 30003, 29999", "ur_rtde", "the sim or a real UR5"),),
)
