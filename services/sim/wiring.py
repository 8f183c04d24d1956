"""What the simulated cell is wired to (`protocols.wiring`): the bus, and the UR controller's TCP ports."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="sim",
    summary="MuJoCo UR5 cell: RTDE shim for ur_rtde, rendered camera frames, ground truth for evaluation",
    publishes=(
        Stream(
            topics.CAMERA_FRAME,
            "camera.frame_rate_hz",
            "header + JPEG bytes (camera.encoding), on the wall clock; also one per render request",
        ),
        Stream(topics.GROUND_TRUTH_POSE, "ground_truth_rate_hz", "evaluation only, never for learning"),
        Stream(
            topics.CONTACT_REPORT,
            "per contact",
            "evaluation only: first pusher contact, arm parts near, box on obstacle",
        ),
        Stream(topics.EVENT, "on change", "`protective_stop`, `object_reset`, `rtde_watchdog`"),
    ),
    serves=(
        Query(topics.RESET_OBJECT, "the person who puts the box back; counted"),
        Query(topics.RENDER_FRAME, "a snapshot now; the frame comes on `camera_frame`"),
        Query(topics.PLACE_BOARD, "hold the calibration chessboard at a pose (`pushlab calibrate`)"),
        Query(topics.PLACE_OBSTACLES, "the [cell] obstacles on the table or off it (`pushlab demo`)"),
    ),
    external=(
        External("serves (TCP)", "`<rtde.host>:30004` RTDE", "UR RTDE protocol 2", "125 Hz for 3.x, 500 Hz for 5.x"),
        External(
            "serves (TCP)", "`<rtde.host>:29999` dashboard", "text lines", "`unlock protective stop`, `stop`, ..."
        ),
        External("serves (TCP)", "`<rtde.host>:30003` script", "URScript upload", "runs the ur_rtde control script"),
    ),
)
