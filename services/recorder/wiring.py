"""What the recorder is wired to (`protocols.wiring`)."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Stream

WIRING = NodeWiring(
    service="recorder",
    summary="writes every message of the lab into the session's MCAP files",
    subscribes_everything=True,
    publishes=(
        Stream(topics.TRANSIT, "flush_period_s", "numbered messages that never arrived, per key; host clock offsets"),
    ),
    external=(
        External(
            "writes",
            "`runs/<session>/<session>.<n>.mcap`",
            "MCAP",
            "a new file per recorder start and past max_file_bytes",
        ),
    ),
)
