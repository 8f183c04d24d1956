"""What the planner is wired to (`protocols.wiring`)."""

from protocols import topics
from protocols.wiring import External, NodeWiring, Query, Stream

WIRING = NodeWiring(
    service="planner",
    summary="plans pushes on OMPL with a push model and executes them closed loop (thesis 3.4, 3.5)",
    subscribes=(Stream(topics.MODEL, note="switches to each announced artifact unless `model_dir` names one"),),
    publishes=(
        Stream(topics.PLAN, "per plan", "every plan made or kept: pushes, predicted poses, the tree"),
        Stream(topics.EXECUTION_PROGRESS, "per plan and push", "where an execution is"),
        Stream(
            topics.EVENT, "when it happens", "`model_loaded`, `model_unreadable`, `execution_started`, `execution_done`"
        ),
    ),
    serves=(
        Query(
            topics.PLAN_PUSHES, "plan start -> goal with a strategy and planner; obstacles: the cell's or the request's"
        ),
        Query(topics.EXECUTE_PLAN, "greedy, MPC, multi-step MPC or open loop to a goal; one at a time"),
    ),
    calls=(
        Query(topics.LOCALIZE, "the box before the first plan and after every push"),
        Query(topics.EXECUTE_PUSH, "each push of a plan"),
        Query(topics.PARK_ARM, "before an execution: clear the camera's view"),
    ),
    external=(
        External(
            "reads", "`model_dir` / the learner's `models_dir`", "model artifacts", "`protocols/model_artifact.py`"
        ),
    ),
)
