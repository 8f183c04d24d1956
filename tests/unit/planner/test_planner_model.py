"""Which model the planner takes: its rollouts repeat one transform along a path (thesis 3.4), so a model that
takes the box's pose as input is refused with the reason, and the newest usable model is the newest without it."""

import os
import time
from pathlib import Path

import pytest

from lab_config import load_lab_config
from protocols.push_geometry import Footprint
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.model_runs import save_model, train_model
from services.learner.training_data import load_training_data
from services.planner.planner_model import newest_artifact, push_model

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"
TINY = LearnerConfig(protocol=TrainingProtocol(epochs_count=1, train_steps_count=5))


def test_a_pose_model_is_refused_and_skipped_as_the_newest(tmp_path: Path) -> None:
    data = load_training_data([FIXTURE], TINY, filtered=False)
    assert data.footprint == Footprint(0.23, 0.162)
    plain = save_model(train_model("N1", data, TINY, 0), tmp_path, {})
    posed = save_model(train_model("N1", data.with_pose(), TINY, 0), tmp_path, {})
    later = time.time() + 10
    os.utime(posed / "model.json", (later, later))  # the pose model is the newest
    lab = load_lab_config()
    with pytest.raises(ValueError, match="takes the box's pose as input; the planner plans with models of the thesis"):
        push_model(lab, posed)
    assert newest_artifact(tmp_path) == plain
    assert push_model(lab, plain).predictor.model_id == plain.name
    only_posed = tmp_path / "posed-only"
    only_posed.mkdir()
    posed.rename(only_posed / posed.name)
    with pytest.raises(LookupError, match="without the box's pose"):
        newest_artifact(only_posed)
