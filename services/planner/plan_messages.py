"""Planner results as bus messages: a planned path as a `Plan` (pushes, predicted poses, tree), an execution's
record as an `ExecuteReply`. Pure conversions."""

from __future__ import annotations

from protocols.messages import ExecuteReply, ObstaclePolygon, Plan, SE2Pose
from protocols.messages.plan import MAX_PLAN_PUSHES
from services.planner.plan_execution import ExecutionRecord
from services.planner.push_planner import PlannedPath


def _pose(p: object) -> SE2Pose:
    x, y, yaw = (float(v) for v in p)  # type: ignore[attr-defined]
    return SE2Pose.of(x, y, yaw)


def plan_message(path: PlannedPath, plan_id: str, model_id: str, obstacles: tuple[ObstaclePolygon, ...]) -> Plan:
    n = min(path.pushes_count, MAX_PLAN_PUSHES)
    return Plan(
        plan_id=plan_id,
        strategy=path.strategy,
        planner=path.planner,
        model_id=model_id,
        start=_pose(path.start),
        goal=_pose(path.goal),
        pushes=tuple(path.specs[:n]),
        predicted_poses=tuple(_pose(p) for p in path.poses[1 : n + 1]),
        exact=path.exact,
        planning_time_s=path.planning_time_s,
        reused=path.reused,
        obstacles=obstacles,
        tree=path.tree,
    )


def execute_reply(request_id: str, record: ExecutionRecord, rotation_weight: float) -> ExecuteReply:
    final = record.trajectory[-1] if record.trajectory else None
    distance = record.final_distance(rotation_weight) if final is not None else None
    return ExecuteReply(
        request_id=request_id,
        reached=record.reached,
        reason=record.reason[:500],
        pushes_count=record.pushes_count,
        plans_count=len(record.plans),
        reused_plans_count=record.reused_plans_count,
        fallback_plans_count=record.fallback_plans_count,
        model_switches_count=record.model_switches_count,
        final_pose=_pose(final) if final is not None else None,
        distance_to_goal=distance,
        planning_time_s=sum(record.solve_times_s),
        trajectory=tuple(_pose(p) for p in record.trajectory[:10_001]),
    )
