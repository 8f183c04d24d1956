"""The box's pose on the table as an optional input: the features it adds, every model kind but the analytic one
trained with it (the pose must change what they predict when it explains the outcome), artifacts that name their
inputs, and pushes of the wrong width or without a pose refused naming what is missing."""

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from protocols import model_artifact as ma
from protocols.messages import PredictRequest
from protocols.push_geometry import Footprint
from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig, TrainingProtocol, UncertaintyConfig
from services.learner.features import FeatureError, PushData, Split
from services.learner.model_runs import train_model
from services.learner.training_data import TrainingData

REF = ma.DataRef(datasets=("synthetic",), sha256="0" * 64, rows=1)
CFG = LearnerConfig(
    protocol=TrainingProtocol(epochs_count=3, train_steps_count=100),
    uncertainty=UncertaintyConfig(ensemble_members_count=2, gp_inducing_count=32, gp_iterations_count=20),
)


def _data(n: int, seed: int) -> PushData:
    """Pushes whose turn depends on where the box is: yaw_T = 4 d (x of the box's start) on top of the push's own
    effect, a table whose friction changes along x."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.08, 0.08, n), rng.uniform(-3, 3, n),
                         rng.uniform(-0.5, 0.5, n), rng.uniform(0.005, 0.03, n)])  # fmt: skip
    start = np.column_stack([rng.uniform(-0.12, 0.12, n), rng.uniform(-0.12, 0.12, n), rng.uniform(-3, 3, n)])
    d = x[:, 4]
    y = np.column_stack([d * np.cos(x[:, 3]), d * np.sin(x[:, 3]), 2.0 * d * x[:, 3] + 40.0 * d * start[:, 0]])
    return PushData(x, y + rng.normal(size=(n, 3)) * 1e-4, tuple(f"{seed}-{i}" for i in range(n)), start)


def _training(n: int = 240) -> TrainingData:
    return TrainingData(Split(_data(n, 0), _data(n // 4, 1), _data(n // 4, 2)), REF, Footprint(0.23, 0.162),
                        False, 0)  # fmt: skip


def test_the_pose_adds_position_cosine_and_sine_of_the_yaw_on_the_same_pushes():
    data = _data(5, 3)
    posed = data.with_pose()
    assert posed.inputs == ma.THESIS_INPUTS + ma.POSE_INPUTS and posed.takes_pose
    assert posed.x.shape == (5, 9) and np.array_equal(posed.x[:, :5], data.x)
    assert np.allclose(posed.x[:, 5:], np.column_stack([data.start[:, :2], np.cos(data.start[:, 2]),
                                                        np.sin(data.start[:, 2])]))  # fmt: skip
    assert posed.sample_ids == data.sample_ids and posed.subset(np.array([1, 3])).x.shape == (2, 9)
    assert np.array_equal(posed.thesis_only().x, data.x)
    split = _training().split.with_pose()
    assert split.test.sample_ids == _training().split.test.sample_ids  # the same split, not a new one
    with pytest.raises(FeatureError, match="no start pose"):
        PushData(data.x, data.y, data.sample_ids).with_pose()
    with pytest.raises(ValueError, match=r"\(n, 3\) rows of x, y, yaw"):
        ma.pose_inputs(np.zeros((2, 2)))


@pytest.mark.parametrize("name", ["hybrid", "N1", "ensemble", "hetero", "GP"])  # B0: the same n_in, 20 s of L-BFGS
def test_every_kind_but_analytic_trains_with_the_pose_and_uses_it(name: str, tmp_path: Path) -> None:
    data = _training().with_pose()
    trained = train_model(name, data, CFG, 0)
    assert trained.artifact.manifest.inputs == ma.THESIS_INPUTS + ma.POSE_INPUTS
    assert trained.artifact.manifest.model_id.endswith("up-s0")
    folder = ma.write_artifact(tmp_path / name, trained.artifact.manifest, trained.artifact.weights)
    predictor = PushPredictor.load(folder)
    assert predictor.takes_pose
    push = data.split.test.x[:1].copy()
    left, right = push.copy(), push.copy()
    left[0, 5], right[0, 5] = -0.1, 0.1  # the same push with the box 20 cm apart on the table
    turn = predictor.predict(right)[0, 2] - predictor.predict(left)[0, 2]
    assert turn == pytest.approx(40.0 * push[0, 4] * 0.2, rel=0.6), name  # the table's effect, learned
    with pytest.raises(ValueError, match=r"must be \(n, 9\) rows of approach_x_m, .*start_sin_yaw"):
        predictor.predict(push[:, :5])


def test_the_analytic_model_refuses_the_pose_and_artifacts_refuse_other_inputs():
    with pytest.raises(ValueError, match="analytic model is physics of the push alone"):
        train_model("analytic", _training().with_pose(), CFG, 0)
    tiny = CFG.model_copy(update={"protocol": TrainingProtocol(epochs_count=1, train_steps_count=5)})
    manifest = train_model("N1", _training(), tiny, 0).artifact.manifest
    assert manifest.inputs == ma.THESIS_INPUTS and not manifest.takes_pose
    with pytest.raises(ValidationError, match="inputs must be the thesis's"):
        ma.Manifest.model_validate(manifest.model_dump() | {"inputs": ("start_x_m",) * 5})


def test_a_request_gives_one_box_pose_per_push_or_none():
    push = (0.0, -0.081, 1.5708, 0.1, 0.02)
    assert PredictRequest(pushes=(push, push), box_poses=((0.0, 0.0, 0.0), (0.1, 0.0, math.pi))).box_poses
    with pytest.raises(ValidationError, match="1 box poses for 2 pushes"):
        PredictRequest(pushes=(push, push), box_poses=((0.0, 0.0, 0.0),))
