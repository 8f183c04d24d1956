"""Which model the planner takes and how it asks it: the newest artifact, with or without the box's pose as input;
a pose model is asked at every step of a rollout from where the box has got to, a thesis-input model once."""

import os
import time
from pathlib import Path

import numpy as np
import pytest

from lab_config import load_lab_config
from protocols import model_artifact as ma
from protocols.push_geometry import Footprint
from protocols.push_predictor import PushPredictor
from protocols.se2 import compose_arrays
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.model_runs import save_model, train_model
from services.learner.training_data import load_training_data
from services.planner.config import PlannerConfig
from services.planner.planner_model import newest_artifact, push_model
from services.planner.planning_cell import PlanningCell
from services.planner.push_controls import ControlMap
from services.planner.push_rollouts import PushModel, roll_out

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"
TINY = LearnerConfig(protocol=TrainingProtocol(epochs_count=1, train_steps_count=5))
REF = ma.DataRef(datasets=("synthetic",), sha256="0" * 64, rows=1)


def test_the_newest_model_is_taken_a_pose_model_too(tmp_path: Path) -> None:
    data = load_training_data([FIXTURE], TINY, filtered=False)
    assert data.footprint == Footprint(0.23, 0.162)
    plain = save_model(train_model("N1", data, TINY, 0), tmp_path, {})
    posed = save_model(train_model("N1", data.with_pose(), TINY, 0), tmp_path, {})
    later = time.time() + 10
    os.utime(posed / "model.json", (later, later))  # the pose model is the newest
    lab = load_lab_config()
    assert newest_artifact(tmp_path) == posed
    model = push_model(lab, posed)
    assert model.takes_pose and not push_model(lab, plain).takes_pose
    with pytest.raises(ValueError, match="takes the box's pose: give each push's start pose"):
        model.transforms(np.array([[0.3, 0.5, 0.5]]))
    assert model.transforms(np.array([[0.3, 0.5, 0.5]]), np.zeros(3)).shape == (1, 3)


def _linear_pose_model() -> PushPredictor:
    """Each push moves the box 1 cm forward plus a tenth of its start x: a model whose push depends on the place."""
    weight = np.zeros((9, 3))
    weight[5, 0] = 0.1  # start_x_m -> x_t_m
    manifest = ma.Manifest(
        model_id="pose-lin", architecture="B0", created_ns=1, inputs=ma.THESIS_INPUTS + ma.POSE_INPUTS,
        normalisation=ma.Normalisation(inputs_a=(0,) * 9, inputs_b=(1,) * 9, outputs_a=(0,) * 3, outputs_b=(1,) * 3),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="w", bias="b"),)),), data=REF,
    )  # fmt: skip
    return PushPredictor(ma.ModelArtifact(manifest, {"w": weight, "b": np.array([0.01, 0.0, 0.0])}))


def test_a_pose_model_is_asked_at_every_step_from_where_the_box_has_got_to() -> None:
    lab = load_lab_config()
    controls = ControlMap(lab.cell.box.footprint, 0.5, (0.01, 0.03))
    model = PushModel(_linear_pose_model(), controls)
    cell = PlanningCell.for_lab(lab, PlannerConfig())
    start = np.array([0.05, 0.0, 0.0])
    candidates = np.array([[0.25, 0.5, 0.5], [0.75, 0.5, 0.5]])
    rolled = roll_out(model, cell, start, candidates, 3)
    assert model.batches_count == 3, "one batched call per step"
    expected = [start]
    for _ in range(3):  # yaw 0 throughout: the box frame is the table's, and x grows by 1 cm + x / 10 a push
        x = expected[-1][0]
        expected.append(compose_arrays(expected[-1], np.array([0.01 + 0.1 * x, 0.0, 0.0])))
    assert rolled.poses[0] == pytest.approx(np.array(expected))
    assert model.path(start, np.repeat(candidates[:1], 3, axis=0)) == pytest.approx(np.array(expected))
    once = PushModel(_linear_pose_model(), controls)
    with_start = once.transforms(candidates, start)
    assert with_start[:, 0] == pytest.approx([0.015, 0.015])
