"""Training on real sim pushes (the 400-push fixture) with a short protocol: every model beats 'no motion' on
the held-out test set; the analytic fit recovers the parameters of data its own model made; the SE(2) loss wraps."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from protocols.limit_surface import predict_transforms
from protocols.push_geometry import Footprint
from protocols.push_predictor import PushPredictor
from services.learner.analytic_fit import fit_analytic
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.evaluation import evaluate, no_motion_errors
from services.learner.features import PushData
from services.learner.model_runs import save_model, train_model
from services.learner.networks import se2_loss
from services.learner.training_data import load_training_data

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"
SHORT = TrainingProtocol(epochs_count=4, train_steps_count=150)


@pytest.fixture(scope="module")
def data():  # type: ignore[no-untyped-def]
    torch.set_num_threads(1)
    return load_training_data([FIXTURE], LearnerConfig(protocol=SHORT), filtered=False)


@pytest.mark.parametrize("name", ["analytic", "hybrid", "B0", "N1", "N2"])
def test_every_model_beats_no_motion_and_round_trips_as_an_artifact(name: str, data, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    cfg = LearnerConfig(protocol=SHORT)
    trained = train_model(name, data, cfg, seed=0)
    err = evaluate(PushPredictor(trained.artifact), data.split.test, 0.5)
    floor = no_motion_errors(data.split.test, 0.5)
    assert err.se2_m < 0.6 * floor.se2_m, (err, floor)
    if name in ("N1", "N2"):
        assert len(trained.validation_losses) == SHORT.epochs_count
        assert trained.validation_losses[-1] < trained.validation_losses[0]
    folder = save_model(trained, tmp_path, {"test_se2_m": err.se2_m})
    loaded = PushPredictor.load(folder)
    assert loaded.predict(data.split.test.x) == pytest.approx(
        PushPredictor(trained.artifact).predict(data.split.test.x)
    )
    assert loaded.artifact.manifest.data.sha256 == data.ref.sha256
    assert loaded.artifact.manifest.metrics["test_se2_m"] == pytest.approx(err.se2_m)


def test_the_analytic_fit_recovers_the_parameters_that_made_the_data() -> None:
    rng = np.random.default_rng(3)
    fp = Footprint(0.23, 0.162)
    n = 300
    u = rng.uniform(0, 1, n)
    pts = np.array([fp.border_point(v) for v in u])
    x = np.column_stack([pts[:, 0], pts[:, 1], pts[:, 2], rng.uniform(-0.5, 0.5, n), rng.uniform(0.005, 0.03, n)])
    y = predict_transforms(x, fp.length_m, fp.width_m, 0.09, 0.45, 40)
    from protocols import model_artifact as ma

    fitted = fit_analytic(PushData(x, y, tuple(str(i) for i in range(n))), fp, 0.5,
                          ma.DataRef(datasets=("synthetic",), sha256="0" * 64, rows=n))  # fmt: skip
    spec = fitted.artifact.manifest.limit_surface
    assert spec is not None
    assert spec.c_m == pytest.approx(0.09, rel=0.05) and spec.pusher_friction == pytest.approx(0.45, abs=0.05)


def test_the_se2_loss_is_the_thesis_distance_with_wrapped_yaw() -> None:
    pred = torch.tensor([[0.03, 0.04, 2 * math.pi - 0.01]])
    target = torch.tensor([[0.0, 0.0, 0.0]])
    assert float(se2_loss(pred, target, 0.5)) == pytest.approx(0.05 + 0.5 * 0.01, abs=1e-6)
    assert float(se2_loss(pred, target, 2.0)) == pytest.approx(0.05 + 2.0 * 0.01, abs=1e-6)
