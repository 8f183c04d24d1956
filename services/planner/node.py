"""Planner bus wiring: the model (a configured artifact, else the newest the learner announces or has on disk),
the `planner/plan` and `planner/execute` queryables, plans and execution progress published as they happen,
and the executors' link to the robot and camera services."""

from __future__ import annotations

import itertools
import logging
import threading
from pathlib import Path

import numpy as np

from protocols import topics
from protocols.bus import Bus, BusError
from protocols.messages import (
    ExecuteReply,
    ExecuteRequest,
    ExecutionProgress,
    LocalizeRequest,
    ModelAnnouncement,
    ParkRequest,
    PlanReply,
    PlanRequest,
    PushRequest,
    PushSpec,
    SE2Pose,
)
from protocols.messages.plan import ExecutionState
from protocols.model_shelf import DEFAULT_MODELS_DIR
from services.planner.config import PlannerConfig
from services.planner.plan_execution import ExecutionRecord, PlanExecutor
from services.planner.plan_messages import execute_reply, plan_message
from services.planner.planning_cell import PlanningCell
from services.planner.push_planner import PushPlanner
from services.planner.push_rollouts import PushModel
from services.runtime.link_error import LinkError
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.planner")


class BusCellLink:
    """The executors' pushes and poses through the robot's `execute_push` and the camera's `localize`."""

    def __init__(self, bus: Bus, config: PlannerConfig, stop: threading.Event, request_id: str) -> None:
        self.bus, self.config, self.stop, self.request_id = bus, config, stop, request_id
        self._ids = itertools.count()

    def _check_stop(self) -> None:
        if self.stop.is_set():
            raise LinkError("the planner is stopping")

    def localize(self) -> SE2Pose:
        """A settled pose; when none comes, the arm is parked clear of the view and it asks once more."""
        self._check_stop()
        t = self.config.localize_timeout_s
        request = LocalizeRequest(settle_timeout_s=t)
        try:
            return self.bus.query(topics.LOCALIZE, request, timeout_s=t + 2.0).pose
        except BusError as exc:
            log.warning("localize: %s; parking the arm and asking again", exc)
        self.park("no settled pose: clear the camera's view")
        try:
            return self.bus.query(topics.LOCALIZE, request, timeout_s=t + 2.0).pose
        except BusError as exc:
            raise LinkError(f"localize (after parking the arm): {exc}") from None

    def push(self, object_pose: SE2Pose, push: PushSpec) -> None:
        self._check_stop()
        request = PushRequest(request_id=f"{self.request_id}-push{next(self._ids)}", object_pose=object_pose, push=push)
        try:
            result = self.bus.query(topics.EXECUTE_PUSH, request, timeout_s=self.config.push_timeout_s)
        except BusError as exc:
            raise LinkError(f"push: {exc}") from None
        if not result.ok:
            raise LinkError(f"push refused: {result.reason}")

    def park(self, reason: str) -> None:
        try:
            self.bus.query(topics.PARK_ARM, ParkRequest(reason=reason), timeout_s=self.config.push_timeout_s)
        except BusError as exc:
            log.warning("park: %s", exc)


class PlannerNode:
    def __init__(self, node: ServiceNode) -> None:
        cfg = node.config
        assert isinstance(cfg, PlannerConfig)
        self.node, self.config = node, cfg
        self.model: PushModel | None = None
        self.model_id = ""
        self._model_lock = threading.Lock()
        self._executing = threading.Lock()
        self._plans = node.bus.publisher(topics.PLAN)
        self._progress = node.bus.publisher(topics.EXECUTION_PROGRESS)
        self._plan_ids = itertools.count()

    # --- the model ---------------------------------------------------------------------------------------------
    def load_model(self, folder: Path) -> None:
        from services.planner.planner_model import push_model

        model = push_model(self.node.lab, folder)
        with self._model_lock:
            self.model, self.model_id = model, model.predictor.model_id
        self.node.event("info", "model_loaded", f"{self.model_id} from {folder}")

    def initial_model(self) -> None:
        from services.planner.planner_model import newest_artifact

        if self.config.model_dir:
            self.load_model(Path(self.config.model_dir))
            return
        learner = self.node.lab.services.get("learner")
        models_dir = Path(str(getattr(learner, "models_dir", DEFAULT_MODELS_DIR)))  # the learner's block, by name
        try:
            self.load_model(newest_artifact(models_dir))
        except LookupError as exc:
            self.node.set_health("degraded", f"no model yet: {exc}")

    def on_announcement(self, message: ModelAnnouncement) -> None:
        if self.config.model_dir:
            return  # a configured model stays
        try:
            self.load_model(Path(message.artifact_path))
        except (ValueError, OSError) as exc:
            self.node.event("warning", "model_unreadable", f"{message.artifact_path}: {exc}"[:500])

    def _current(self) -> tuple[PushModel, str]:
        with self._model_lock:
            if self.model is None:
                raise LookupError("no push model: train one (pushlab train) or set services.planner.model_dir")
            return self.model, self.model_id

    def _planner(self, model: PushModel, request: PlanRequest | ExecuteRequest) -> PushPlanner:
        cell = PlanningCell.for_lab(self.node.lab, self.config, obstacles=request.obstacles)
        return PushPlanner(model, cell, self.config, seed=request.seed)

    # --- plan --------------------------------------------------------------------------------------------------
    def plan(self, request: PlanRequest) -> PlanReply:
        try:
            model, model_id = self._current()
            planner = self._planner(model, request)
            path = planner.plan(
                request.start.as_tuple(), request.goal.as_tuple(), request.strategy, request.planner,
                request.time_limit_s or None, include_tree=request.include_tree,
            )  # fmt: skip
        except (LookupError, ValueError) as exc:
            return PlanReply(request_id=request.request_id, ok=False, reason=str(exc)[:500])
        message = plan_message(path, f"plan-{next(self._plan_ids)}", model_id, planner.cell.obstacle_polygons())
        self._plans.put(message)
        ok = path.exact and path.pushes_count > 0
        reason = "" if ok else f"no exact solution within {request.time_limit_s or self.config.plan_time_limit_s:g} s"
        return PlanReply(request_id=request.request_id, ok=ok, reason=reason, plan=message)

    # --- execute -----------------------------------------------------------------------------------------------
    def execute(self, request: ExecuteRequest) -> ExecuteReply:
        if not self._executing.acquire(blocking=False):
            return ExecuteReply(
                request_id=request.request_id, reached=False, reason="busy: another execution is running",
                pushes_count=0, plans_count=0,
            )  # fmt: skip
        try:
            return self._execute(request)
        finally:
            self._executing.release()

    def _execute(self, request: ExecuteRequest) -> ExecuteReply:
        try:
            model, model_id = self._current()
            planner = self._planner(model, request)
            if not planner.cell.valid_poses(np.array([request.goal.as_tuple()]))[0]:
                raise ValueError(f"the goal {request.goal.as_tuple()} is off the table or too near an obstacle")
        except (LookupError, ValueError) as exc:
            return ExecuteReply(
                request_id=request.request_id, reached=False, reason=str(exc)[:500], pushes_count=0, plans_count=0
            )
        link = BusCellLink(self.node.bus, self.config, self.node.stop, request.request_id)
        obstacles = planner.cell.obstacle_polygons()
        published = [0]

        def progress(state: ExecutionState, record: ExecutionRecord, message: str) -> None:
            for path in record.plans[published[0] :]:
                plan_id = f"{request.request_id}-plan{published[0]}"
                self._plans.put(plan_message(path, plan_id, path.model_id or model_id, obstacles))
                published[0] += 1
            distance = record.final_distance(self.config.rotation_weight_m_per_rad) if record.trajectory else None
            pose = SE2Pose.of(*record.trajectory[-1]) if record.trajectory else None
            self._progress.put(
                ExecutionProgress(
                    request_id=request.request_id, state=state, pushes_count=record.pushes_count,
                    plans_count=len(record.plans), pose=pose, distance_to_goal=distance, message=message[:500],
                )
            )  # fmt: skip

        link.park(f"execution {request.request_id}: clear the camera's view")
        self.node.event("info", "execution_started", f"{request.request_id}: {request.executor} to {request.goal}")
        try:
            record = PlanExecutor(planner, link, self.config, progress, lambda: self._current()[0]).run(
                request.executor, request.goal.as_tuple(), request.strategy, request.planner,
                request.max_pushes_count or None,
            )  # fmt: skip
        except LinkError as exc:  # the first localisation failed
            return ExecuteReply(
                request_id=request.request_id, reached=False, reason=str(exc)[:500], pushes_count=0, plans_count=0
            )
        reply = execute_reply(request.request_id, record, self.config.rotation_weight_m_per_rad)
        self.node.event(
            "info" if reply.reached else "warning", "execution_done",
            f"{request.request_id}: {'reached' if reply.reached else 'not reached'} after {reply.pushes_count} "
            f"pushes {reply.reason}",
        )  # fmt: skip
        return reply


def run(node: ServiceNode) -> None:
    planner = PlannerNode(node)
    planner.initial_model()
    node.bus.subscribe(topics.MODEL, lambda message, key: planner.on_announcement(message))
    node.bus.serve(topics.PLAN_PUSHES, planner.plan, workers=1)
    node.bus.serve(topics.EXECUTE_PLAN, planner.execute, workers=2)  # the second answers "busy" at once
    node.ready(f"model {planner.model_id or 'none yet'}")
    while not node.stop.wait(1.0):
        if planner.model is not None:
            node.set_health("ok", f"model {planner.model_id}")
