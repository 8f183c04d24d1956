"""Trained push-model artifacts (thesis 3.3): their announcements, and predictions asked of the learner over the
bus (the thesis's ROS-node path, for users without the artifact at hand)."""

from __future__ import annotations

from pydantic import Field, model_validator

from protocols.messages.base import Message

#: pushes one prediction query may carry (a planner's sampling call; larger batches should load the artifact)
MAX_PREDICT_PUSHES = 4_096  # also the most items any protocol value may hold (protocols/values.py)


class ModelAnnouncement(Message):
    """The learner wrote a model artifact; planners may load it."""

    model_id: str = Field(min_length=1)
    architecture: str = Field(min_length=1, description="e.g. B0, N1, N2")
    artifact_path: str = Field(min_length=1)
    datasets: tuple[str, ...]
    validation_loss_se2: float = Field(ge=0)


class LearningProgress(Message):
    """One point of the learner's live learning curve: a model trained online on the pushes the explorer has written
    so far, its errors on the dataset's fixed validation and test pushes (each push's part is fixed by its id), and
    whether it became the announced model."""

    model_id: str = Field(min_length=1, max_length=200)
    architecture: str = Field(min_length=1, max_length=40)
    pushes_seen: int = Field(ge=0, description="samples in the dataset when this version's training began")
    train_count: int = Field(ge=0)
    validation_count: int = Field(ge=0)
    test_count: int = Field(ge=0)
    validation_se2_m: float = Field(ge=0, description="mean SE(2) error on the validation pushes")
    test_se2_m: float = Field(ge=0, description="mean SE(2) error on the held-out test pushes (reported only)")
    best_validation_se2_m: float = Field(
        ge=0, description="the announced model's error on the same validation pushes (this one's if it is that model)"
    )
    probe_spread_m: float | None = Field(
        default=None, ge=0, description="mean predicted SE(2) spread (1 sigma) on fixed probe pushes; None: point model"
    )
    accepted: bool = Field(description="this version was written and announced")
    reason: str = Field(default="", max_length=300, description="why it was or was not")
    training_s: float = Field(ge=0)
    validation_noise_m: float = Field(
        default=0.0, ge=0, description="the validation error's standard error: what an improvement must exceed"
    )
    stale_count: int = Field(default=0, ge=0, description="versions in a row not better by more than the noise")
    learning_stopped: bool = Field(default=False, description="the stopping rule holds: exploring more teaches little")
    warm_start_from: str = Field(
        default="", max_length=200, description="the version this one's training started from (''; from scratch)"
    )


class PredictRequest(Message):
    """Predict the transforms P -> P' (P's frame) of pushes given as thesis inputs (x_A, y_A, alpha, beta, d)."""

    model_id: str = Field(default="", max_length=200, description="'' = the newest announced model")
    pushes: tuple[tuple[float, float, float, float, float], ...] = Field(min_length=1, max_length=MAX_PREDICT_PUSHES)
    with_covariance: bool = Field(
        default=False, description="also each push's 3 x 3 covariance; refused for a model without uncertainty"
    )
    box_poses: tuple[tuple[float, float, float], ...] = Field(
        default=(),
        max_length=MAX_PREDICT_PUSHES,
        description="the box's table-frame pose (x m, y m, yaw rad) at each push's start: needed by a model that "
        "takes the pose as input, one per push; ignored by one that does not",
    )

    @model_validator(mode="after")
    def _one_pose_per_push(self) -> PredictRequest:
        if self.box_poses and len(self.box_poses) != len(self.pushes):
            raise ValueError(f"{len(self.box_poses)} box poses for {len(self.pushes)} pushes: give one per push")
        return self


#: a 3 x 3 covariance of (x_T, y_T, gamma_T), row by row (m^2, m^2, m rad, ..., rad^2)
Covariance = tuple[float, float, float, float, float, float, float, float, float]


class PredictReply(Message):
    model_id: str = Field(min_length=1)
    transforms: tuple[tuple[float, float, float], ...] = Field(description="x_T (m), y_T (m), gamma_T (rad): means")
    covariances: tuple[Covariance, ...] = Field(
        default=(), description="one per push when asked for (with_covariance), else none"
    )
    tail_dof: float | None = Field(
        default=None,
        gt=2,
        description="with covariances: the Student-t's degrees of freedom around each mean (the covariance is the "
        "law's covariance); None: Gaussian",
    )
