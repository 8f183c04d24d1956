"""Every message type of the bus, importable from one place."""

from protocols.messages.arm import ArmState, ParkReply, ParkRequest
from protocols.messages.base import Message, now_ns
from protocols.messages.bench import BusProbe
from protocols.messages.camera import CameraFrameHeader, CameraIntrinsics
from protocols.messages.event import LogEvent
from protocols.messages.geometry import Pose3D, SE2Pose
from protocols.messages.host import ClockReply, ClockRequest, HostReport, JoinReply, JoinRequest
from protocols.messages.model import LearningProgress, ModelAnnouncement, PredictReply, PredictRequest
from protocols.messages.plan import (
    ExecuteReply,
    ExecuteRequest,
    ExecutionProgress,
    ObstaclePolygon,
    Plan,
    PlanReply,
    PlanRequest,
    PlanTree,
)
from protocols.messages.pose import LocalizeRequest, ObjectPose
from protocols.messages.push import PushRequest, PushResult, PushSample, PushSpec
from protocols.messages.sim import (
    BoardPlaced,
    BoardPlacement,
    ContactReport,
    FrameReply,
    FrameRequest,
    ObstaclesPlaced,
    ObstaclesPlacement,
    ResetObjectReply,
    ResetObjectRequest,
)
from protocols.messages.status import DeniedOperation, Heartbeat, HubStatus, ServiceStatus
from protocols.messages.transit import HostClock, KeyLoss, TransitReport

__all__ = [
    "ArmState",
    "BoardPlaced",
    "BoardPlacement",
    "BusProbe",
    "CameraFrameHeader",
    "CameraIntrinsics",
    "ClockReply",
    "ClockRequest",
    "ContactReport",
    "DeniedOperation",
    "ExecuteReply",
    "ExecuteRequest",
    "ExecutionProgress",
    "FrameReply",
    "FrameRequest",
    "Heartbeat",
    "HostClock",
    "HostReport",
    "HubStatus",
    "JoinReply",
    "JoinRequest",
    "KeyLoss",
    "LearningProgress",
    "LocalizeRequest",
    "LogEvent",
    "Message",
    "ModelAnnouncement",
    "ObjectPose",
    "ObstaclePolygon",
    "ObstaclesPlaced",
    "ObstaclesPlacement",
    "ParkReply",
    "ParkRequest",
    "Plan",
    "PlanReply",
    "PlanRequest",
    "PlanTree",
    "Pose3D",
    "PredictReply",
    "PredictRequest",
    "PushRequest",
    "PushResult",
    "PushSample",
    "PushSpec",
    "ResetObjectReply",
    "ResetObjectRequest",
    "SE2Pose",
    "ServiceStatus",
    "TransitReport",
    "now_ns",
]
