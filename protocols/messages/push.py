"""Pushes (thesis 3.1), requests to execute them, and the samples exploration records (thesis 3.2.1)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from protocols.messages.base import Message
from protocols.messages.geometry import SE2Pose
from protocols.values import Value

#: thesis table 3.1: push angle beta is sampled from U(-0.5, 0.5) rad
PUSH_ANGLE_LIMIT_RAD = 0.5

ObjectVariant = Literal["A", "B", "C"]
Zone = Literal["inner", "safety", "emergency"]


class PushSpec(Value):
    """A push in the object frame (thesis 3.1): approach point on the border, inward normal, push angle, distance.
    A value inside messages (requests, samples, plans), not a message of its own."""

    border_param: float = Field(ge=0.0, le=1.0, description="position on the object border mapped to [0, 1]")
    approach_x_m: float = Field(ge=-1.0, le=1.0, description="approach point A, object frame (a table-top object)")
    approach_y_m: float = Field(ge=-1.0, le=1.0)
    approach_normal_rad: float = Field(
        ge=-math.pi - 1e-9, le=math.pi + 1e-9, description="alpha: angle of the inward normal, object frame"
    )
    push_angle_rad: float = Field(
        ge=-PUSH_ANGLE_LIMIT_RAD,
        le=PUSH_ANGLE_LIMIT_RAD,
        description="beta: push direction relative to normal",
    )
    distance_m: float = Field(gt=0.0, le=0.2, description="d: pusher travel after contact")


class PushRequest(Message):
    """Ask the robot to execute one push on an object believed to be at `object_pose` (table frame)."""

    request_id: str = Field(min_length=1)
    object_id: str = "box"
    object_pose: SE2Pose
    push: PushSpec
    snapshots: bool = Field(default=False, description="trigger camera frames at Start and at contact (4.1.2)")
    view_clear: bool = Field(
        default=True, description="end where the arm cannot hide the box from the camera (else above Start)"
    )


class PushResult(Message):
    """The robot's answer to a PushRequest."""

    request_id: str = Field(min_length=1)
    ok: bool
    reason: str = ""
    started_ns: int = Field(ge=0)
    contact_ns: int | None = Field(default=None, ge=0, description="pusher at the approach point (snapshot 2)")
    finished_ns: int = Field(ge=0)
    snapshot_seqs: tuple[int, ...] = Field(
        default=(),
        max_length=2,
        description="seq on sim/camera_frame of the frames triggered at Start and at contact; -1: that trigger failed",
    )


SNAPSHOT_MOMENTS = ("before", "contact", "after")


class PushSample(Message):
    """One recorded push: the push, the pose before and after (thesis 3.2.1), plus bookkeeping. `stamp_ns` is
    when the result pose was localised."""

    sample_id: str = Field(min_length=1, max_length=120, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
    dataset: str = Field(min_length=1)
    session: str = Field(default="", description="lab session that recorded it")
    robot: str = Field(default="r0", min_length=1, description="which robot of a farm")
    protocol: int = Field(ge=1, le=4, description="exploration protocol of thesis table 3.1")
    object_variant: ObjectVariant
    zone: Zone
    push: PushSpec
    start_pose: SE2Pose
    result_pose: SE2Pose
    start_stamp_ns: int = Field(default=0, ge=0, description="when P was localised")
    push_started_ns: int = Field(default=0, ge=0)
    contact_ns: int = Field(default=0, ge=0, description="pusher at the approach point; 0 if never seen")
    push_finished_ns: int = Field(default=0, ge=0)
    rejections_count: int = Field(default=0, ge=0, description="pushes rejected by the safety zone before this one")
    interventions_count: int = Field(default=0, ge=0, description="box put back (emergency zone) before this push")
    localize_retries_count: int = Field(default=0, ge=0, description="failed localisations retried for this push")
    snapshot_files: tuple[str, ...] = Field(default=(), description="before, contact, after: paths in the dataset")
