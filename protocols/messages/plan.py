"""Push planning and plan execution (thesis 3.4, 3.5): plan and execute requests, the plans the planner makes
(pushes, the poses the model predicts, the planning tree) and the progress of an execution."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose
from protocols.messages.push import PushSpec
from protocols.values import LabMetres, Value

PlanningStrategy = Literal["random", "directed", "steered", "chained"]
PlannerName = Literal["RRT", "KPIECE1", "SST"]
ExecutorName = Literal["greedy", "mpc", "multi_step", "open_loop"]
#: the largest planning tree a Plan carries (a 3 s RRT solve grows a few thousand nodes)
MAX_TREE_VERTICES = 20_000
MAX_PLAN_PUSHES = 2_000


class ObstaclePolygon(Value):
    """A convex obstacle on the table: its outline in the table frame, vertices in order."""

    vertices_m: tuple[tuple[LabMetres, LabMetres], ...] = Field(min_length=3, max_length=64)


class PlanTree(Value):
    """The planner's tree: vertex poses (x, y, yaw, table frame) and each vertex's parent (-1: a root)."""

    poses: tuple[tuple[LabMetres, LabMetres, float], ...] = Field(max_length=MAX_TREE_VERTICES)
    parents: tuple[int, ...] = Field(max_length=MAX_TREE_VERTICES)


class Plan(Message):
    """A push plan: the pushes in order and the poses the model predicts after each."""

    plan_id: str = Field(min_length=1)
    strategy: PlanningStrategy
    planner: PlannerName = "RRT"
    model_id: str = ""
    start: SE2Pose
    goal: SE2Pose
    pushes: tuple[PushSpec, ...] = Field(max_length=MAX_PLAN_PUSHES)
    predicted_poses: tuple[SE2Pose, ...] = Field(description="one per push: the pose after it")
    exact: bool
    planning_time_s: float = Field(ge=0)
    reused: bool = Field(default=False, description="the rest of the previous plan, kept (not a new solve)")
    obstacles: tuple[ObstaclePolygon, ...] = ()
    tree: PlanTree | None = None


class PlanRequest(Message):
    """Plan pushes from `start` to `goal`. `obstacles` None: the cell's; `time_limit_s` 0: the configured one."""

    request_id: str = Field(min_length=1, max_length=120)
    start: SE2Pose
    goal: SE2Pose
    obstacles: tuple[ObstaclePolygon, ...] | None = Field(default=None, max_length=64)
    strategy: PlanningStrategy = "chained"
    planner: PlannerName = "RRT"
    time_limit_s: float = Field(default=0.0, ge=0, le=600)
    seed: int = Field(default=1, ge=0, le=2**31 - 1)
    include_tree: bool = True


class PlanReply(Message):
    request_id: str = Field(min_length=1)
    ok: bool
    reason: str = ""
    plan: Plan | None = None


class ExecuteRequest(Message):
    """Push the box from where the camera sees it to `goal`, closing the loop through robot and camera."""

    request_id: str = Field(min_length=1, max_length=120)
    goal: SE2Pose
    executor: ExecutorName = "multi_step"
    strategy: PlanningStrategy = "chained"
    planner: PlannerName = "RRT"
    obstacles: tuple[ObstaclePolygon, ...] | None = Field(default=None, max_length=64)
    max_pushes_count: int = Field(default=0, ge=0, le=10_000, description="0: the configured limit")
    seed: int = Field(default=1, ge=0, le=2**31 - 1)


ExecutionState = Literal["localizing", "planning", "pushing", "reached", "failed"]


class ExecutionProgress(Message):
    """Where an execution is: after each plan and each push."""

    request_id: str = Field(min_length=1)
    state: ExecutionState
    pushes_count: int = Field(ge=0)
    plans_count: int = Field(ge=0)
    pose: SE2Pose | None = None
    distance_to_goal: float | None = Field(default=None, ge=0)
    message: str = ""


class ExecuteReply(Message):
    request_id: str = Field(min_length=1)
    reached: bool
    reason: str = ""
    pushes_count: int = Field(ge=0)
    plans_count: int = Field(ge=0)
    reused_plans_count: int = Field(default=0, ge=0)
    fallback_plans_count: int = Field(
        default=0, ge=0, description="plans made at the planner's fallback confidence (none kept the configured one)"
    )
    model_switches_count: int = Field(default=0, ge=0, description="new model versions taken up between plans")
    final_pose: SE2Pose | None = None
    distance_to_goal: float | None = Field(default=None, ge=0)
    planning_time_s: float = Field(default=0.0, ge=0, description="all solves of this execution together")
    trajectory: tuple[SE2Pose, ...] = Field(default=(), max_length=10_001, description="localised poses")
