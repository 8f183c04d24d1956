"""What the learner is wired to (`protocols.wiring`)."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="learner",
    summary="announces push-model artifacts and answers predictions with them (thesis 3.3, 4.3)",
    publishes=(
        Stream(
            topics.MODEL,
            "per new model",
            "each artifact folder that appears under `models_dir`, once (a "
            "restarted learner skips those in `models_dir/announced.log`)",
        ),
        Stream(
            topics.LEARNER_PROGRESS,
            "per online version",
            "with `[online] dataset_dir`: each version trained on the growing dataset, its validation and test "
            "errors, the probe pushes' spread, kept or not and why",
        ),
        Stream(
            topics.EVENT,
            "when it happens",
            "`model_announced`, `model_unreadable`, `announcement_ledger_unwritable`, `online_version`, "
            "`online_training_failed`",
        ),
    ),
    serves=(
        Query(
            topics.PREDICT,
            "transforms P -> P' of up to 4,096 pushes with a named (or the newest) model; with `with_covariance`, "
            "each push's 3 x 3 covariance too (refused, naming the model, for a point model); `box_poses` (one "
            "table-frame pose per push) for a model that takes the box's pose (refused, naming the model, "
            "without them)",
        ),
    ),
    external=(
        External("reads", "`models_dir`", "model artifacts", "`protocols/model_artifact.py`, from `pushlab train`"),
        External("reads", "`[online] dataset_dir`", "Parquet + JSON", "the dataset the explorer writes (online)"),
        External("writes", "`models_dir`", "model artifacts", "online versions that validate better"),
        External("writes", "`models_dir/announced.log`", "text", "the versions announced, one line each"),
    ),
)
