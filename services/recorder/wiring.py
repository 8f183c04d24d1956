"""What the recorder is wired to (`protocols.wiring`)."""

from protocols.wiring import External, NodeWiring

WIRING = NodeWiring(
    service="recorder",
    summary="writes every message of the lab into the session's MCAP files",
    subscribes_everything=True,
    external=(
        External(
            "writes",
            "`runs/<session>/<session>.<n>.mcap`",
            "MCAP",
            "a new file per recorder start and past max_file_bytes",
        ),
    ),
)
