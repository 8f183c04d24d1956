"""What the explorer is wired to (`protocols.wiring`)."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="explorer",
    summary="explores pushes (random, by coverage, or where the model is unsure) with safety zones and writes the "
    "push dataset (thesis 3.2, 4.1.2)",
    subscribes=(
        Stream(
            topics.CAMERA_FRAME,
            note="keeps the newest frames: the snapshots (Start and contact by the robot's trigger; after: the frame "
            "P' was measured on)",
        ),
        Stream(
            topics.LEARNER_PROGRESS,
            note="with `stop_when_learned`: the first version whose `learning_stopped` holds ends the exploration",
        ),
    ),
    publishes=(
        Stream(topics.PUSH_SAMPLE, "per push", "every written sample, the same row as the dataset's"),
        Stream(
            topics.EVENT,
            "when it happens",
            "`intervention`, `push_failed`, `localize_retry`, `snapshot_missing`, `uncertainty_fallback`, "
            "`exploration_paused`, `exploration_done`",
        ),
    ),
    calls=(
        Query(topics.LOCALIZE, "P before a push (unless the last P' is still valid) and P' after it"),
        Query(topics.EXECUTE_PUSH, "with snapshots at Start and at contact"),
        Query(topics.RESET_OBJECT, "the box left the safety zone: put it back (a counted intervention)"),
        Query(topics.PARK_ARM, "on start, and before retrying a failed localisation"),
        Query(
            topics.PREDICT,
            "strategy `uncertainty`: the candidate pushes' covariances from the newest model, within "
            "`predict_timeout_s` (else the push is chosen by coverage, counted)",
        ),
    ),
    external=(External("writes", "`dataset_dir`", "Parquet + JSON + JPEG", "`protocols/push_dataset.py`, crash-safe"),),
)
