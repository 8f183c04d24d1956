"""Every stream and queryable of the lab, declared once: key, message type and how it is sent.

Services never spell a key string: they take a topic from here and ask it for its key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

from protocols import keys
from protocols.messages import (
    ArmState,
    BoardPlaced,
    BoardPlacement,
    BusProbe,
    CameraFrameHeader,
    ClockReply,
    ClockRequest,
    ContactReport,
    ExecuteReply,
    ExecuteRequest,
    ExecutionProgress,
    FrameReply,
    FrameRequest,
    Heartbeat,
    HostReport,
    HubStatus,
    JoinReply,
    JoinRequest,
    LearningProgress,
    LocalizeRequest,
    LogEvent,
    Message,
    ModelAnnouncement,
    ObjectPose,
    ObstaclesPlaced,
    ObstaclesPlacement,
    ParkReply,
    ParkRequest,
    Plan,
    PlanReply,
    PlanRequest,
    PredictReply,
    PredictRequest,
    PushRequest,
    PushResult,
    PushSample,
    ResetObjectReply,
    ResetObjectRequest,
    ServiceStatus,
    TransitReport,
)

M = TypeVar("M", bound=Message)
Req = TypeVar("Req", bound=Message)
Rep = TypeVar("Rep", bound=Message)

#: placeholder service of topics every service publishes for itself (heartbeat, event)
EACH_SERVICE = "*"


@dataclass(frozen=True)
class StreamTopic(Generic[M]):
    """A pub/sub stream. `service` is the publisher, or EACH_SERVICE for per-service streams."""

    service: str
    name: str
    model: type[M]
    binary: bool = False
    description: str = ""
    #: True for high-rate streams where a fresh sample beats an old one (frames, arm state): the
    #: publisher drops under congestion. False (default): it blocks, so nothing is lost.
    drop_when_congested: bool = False

    def key(self, lab_id: str, service: str | None = None) -> str:
        owner = self.service if self.service != EACH_SERVICE else service
        if owner is None or owner == EACH_SERVICE:
            raise ValueError(f"topic {self.name!r} is published by each service: name the service")
        return keys.make_key(lab_id, owner, self.name)

    def pattern(self, lab_id: str) -> str:
        """Key expression a subscriber uses: the concrete key, or a wildcard over services."""
        if self.service == EACH_SERVICE:
            return f"{keys.ROOT}/{keys.check_name('lab id', lab_id)}/*/{self.name}"
        return self.key(lab_id)


@dataclass(frozen=True)
class QueryTopic(Generic[Req, Rep]):
    """A request that needs an answer, served by one queryable. Served pairs are also published on
    `<key>/request` and `<key>/reply` so the session log and monitors see them."""

    service: str
    name: str
    request_model: type[Req]
    reply_model: type[Rep]
    description: str = ""
    #: True when answering it moves nothing and changes no state: a viewer role may call it (issue 14)
    read_only: bool = False

    def key(self, lab_id: str) -> str:
        return keys.make_key(lab_id, self.service, self.name)

    @property
    def request_log(self) -> StreamTopic[Req]:
        return StreamTopic(self.service, f"{self.name}/request", self.request_model)

    @property
    def reply_log(self) -> StreamTopic[Rep]:
        return StreamTopic(self.service, f"{self.name}/reply", self.reply_model)


# --- streams ----------------------------------------------------------------------------------------
HEARTBEAT = StreamTopic(EACH_SERVICE, "heartbeat", Heartbeat, description="liveness of each service")
EVENT = StreamTopic(EACH_SERVICE, "event", LogEvent, description="notable events of each service")
SERVICE_STATUS = StreamTopic("launcher", "service_status", ServiceStatus, description="supervision state")
HOST_REPORT = StreamTopic(
    EACH_SERVICE, "host_report", HostReport, description="a host agent's services and clock offset"
)
#: a join is a stream, not a query: the hub lets a host's role publish on its own key only, so the key's owner is
#: who asks (a query's queryable cannot tell who called it)
JOIN_REQUEST = StreamTopic(EACH_SERVICE, "join", JoinRequest, description="a host agent asks to run its part")
JOIN_REPLY = StreamTopic("launcher", "join_reply", JoinReply, description="the launcher's verdict on each join")
HUB_STATUS = StreamTopic(
    "launcher", "hub_status", HubStatus, description="the hub: access control, refused operations per role and key"
)
TRANSIT = StreamTopic(
    "recorder", "transit", TransitReport, description="what the recorder never received; the clocks it corrected"
)
ARM_STATE = StreamTopic(
    "robot", "arm_state", ArmState, drop_when_congested=True, description="arm state read over RTDE"
)
CAMERA_FRAME = StreamTopic(
    "sim",
    "camera_frame",
    CameraFrameHeader,
    binary=True,
    drop_when_congested=True,
    description="rendered frames",
)
OBJECT_POSE = StreamTopic("camera", "object_pose", ObjectPose, description="tag-based box pose, table frame")
GROUND_TRUTH_POSE = StreamTopic(
    "sim", "ground_truth_pose", ObjectPose, description="evaluation only: never used for learning"
)
PUSH_SAMPLE = StreamTopic("explorer", "push_sample", PushSample, description="recorded exploration pushes")
PLAN = StreamTopic("planner", "plans", Plan, description="push plans with their trees")
EXECUTION_PROGRESS = StreamTopic(
    "planner", "execution_progress", ExecutionProgress, description="where a plan execution is, per plan and push"
)
MODEL = StreamTopic("learner", "model", ModelAnnouncement, description="trained model artifacts")
LEARNER_PROGRESS = StreamTopic(
    "learner", "progress", LearningProgress, description="the online learning curve: each version trained"
)
CONTACT_REPORT = StreamTopic("sim", "contact", ContactReport, description="evaluation only: pusher/arm contacts")
BENCH_PING = StreamTopic("bench", "ping", BusProbe, description="bus benchmark: ping")
BENCH_PONG = StreamTopic("bench_echo", "pong", BusProbe, description="bus benchmark: echo of each ping")

# --- queryables -------------------------------------------------------------------------------------
EXECUTE_PUSH = QueryTopic("robot", "execute_push", PushRequest, PushResult, description="run one push")
LOCALIZE = QueryTopic(
    "camera", "localize", LocalizeRequest, ObjectPose, description="settled object pose", read_only=True
)
PARK_ARM = QueryTopic("robot", "park", ParkRequest, ParkReply, description="arm to its park point, clear of the view")

STREAMS: tuple[StreamTopic, ...] = (
    HEARTBEAT,
    EVENT,
    SERVICE_STATUS,
    HOST_REPORT,
    JOIN_REQUEST,
    JOIN_REPLY,
    HUB_STATUS,
    TRANSIT,
    ARM_STATE,
    CAMERA_FRAME,
    OBJECT_POSE,
    GROUND_TRUTH_POSE,
    PUSH_SAMPLE,
    PLAN,
    EXECUTION_PROGRESS,
    MODEL,
    LEARNER_PROGRESS,
    CONTACT_REPORT,
    BENCH_PING,
    BENCH_PONG,
)
RESET_OBJECT = QueryTopic(
    "sim", "reset_object", ResetObjectRequest, ResetObjectReply, description="put the box back (counted)"
)
RENDER_FRAME = QueryTopic(
    "sim", "render_frame", FrameRequest, FrameReply, description="publish a frame now", read_only=True
)

PLACE_BOARD = QueryTopic("sim", "place_board", BoardPlacement, BoardPlaced, description="calibration board")
PLACE_OBSTACLES = QueryTopic(
    "sim", "place_obstacles", ObstaclesPlacement, ObstaclesPlaced, description="the cell's obstacles on or off"
)
PREDICT = QueryTopic(
    "learner", "predict", PredictRequest, PredictReply, description="push model predictions", read_only=True
)
PLAN_PUSHES = QueryTopic(
    "planner",
    "plan",
    PlanRequest,
    PlanReply,
    description="plan pushes start -> goal (plans, moves nothing)",
    read_only=True,
)
EXECUTE_PLAN = QueryTopic(
    "planner", "execute", ExecuteRequest, ExecuteReply, description="push the box to a goal, closed loop"
)

HUB_CLOCK = QueryTopic(
    "launcher", "clock", ClockRequest, ClockReply, description="the hub machine's wall clock (NTP-style)",
    read_only=True,
)  # fmt: skip

QUERIES: tuple[QueryTopic, ...] = (
    EXECUTE_PUSH, LOCALIZE, PARK_ARM, RESET_OBJECT, RENDER_FRAME, PLACE_BOARD, PLACE_OBSTACLES, PREDICT,
    PLAN_PUSHES, EXECUTE_PLAN, HUB_CLOCK,
)  # fmt: skip


def all_streams() -> tuple[StreamTopic, ...]:
    logs = tuple(t for q in QUERIES for t in (q.request_log, q.reply_log))
    return STREAMS + logs


def stream_for_key(key: str) -> StreamTopic | None:
    """The declared stream a concrete key belongs to (None for keys nobody declared)."""
    parts = keys.split_key(key)
    if parts is None:
        return None
    for topic in all_streams():
        if topic.name == parts.topic and topic.service in (parts.service, EACH_SERVICE):
            return topic
    return None
