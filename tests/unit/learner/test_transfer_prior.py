"""Transfer by a prior: a hybrid fitted on a few pushes of another object with the first object's residual
correction as the centre of its ridge. Where the objects share most of what the analytic model gets wrong, the
prior beats fitting those few pushes alone; a prior that does not fit the inputs is refused naming why. And
fine-tuning: a network started from the first object's weights, in its normalisation."""

from pathlib import Path

import numpy as np
import pytest

from protocols import model_artifact as ma
from protocols.push_predictor import PushPredictor
from services.learner.analytic_fit import fit_hybrid
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.evaluation import evaluate
from services.learner.features import PushData, Split
from services.learner.networks import N1, N2, PushNet, load_layers, net_layers
from services.learner.training import train_net
from services.learner.training_data import load_training_data

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"
W = 0.5


def _changed(data: PushData) -> PushData:
    """Another object: every push turns 8 mrad more and drifts 1 mm to the side (a weight off-centre)."""
    return PushData(data.x, data.y + np.array([0.0, 0.001, 0.008]), data.sample_ids, data.start)


def test_a_prior_from_the_first_object_beats_thirty_pushes_alone():
    source = load_training_data([FIXTURE], LearnerConfig(), filtered=False)
    prior = fit_hybrid(source.split.train, source.footprint, W, source.ref, 0)
    target_test = _changed(source.split.test)
    few = _changed(source.split.validation).subset(np.arange(30))
    adapted = fit_hybrid(few, source.footprint, W, source.ref, 0, prior=prior.artifact)
    alone = fit_hybrid(few, source.footprint, W, source.ref, 0)
    assert adapted.artifact.manifest.training["prior"] == prior.artifact.manifest.model_id
    assert adapted.artifact.manifest.training["ridge_ratio"] is not None  # the prior's correction is used
    errors = {name: evaluate(PushPredictor(m.artifact), target_test, W).se2_m
              for name, m in (("adapted", adapted), ("alone", alone), ("unchanged", prior))}  # fmt: skip
    assert errors["adapted"] < errors["alone"] and errors["adapted"] < errors["unchanged"], errors


def test_a_prior_of_other_inputs_or_another_kind_is_refused():
    source = load_training_data([FIXTURE], LearnerConfig(), filtered=False)
    few = source.split.validation.subset(np.arange(30))
    posed = fit_hybrid(few.with_pose(), source.footprint, W, source.ref, 0)
    with pytest.raises(ValueError, match="a prior must be a hybrid model of the same 5 inputs"):
        fit_hybrid(few, source.footprint, W, source.ref, 0, prior=posed.artifact)
    analytic = ma.ModelArtifact(posed.artifact.manifest.model_copy(update={"kind": "mlp"}), posed.artifact.weights)
    with pytest.raises(ValueError, match="is a mlp of 9"):
        fit_hybrid(few.with_pose(), source.footprint, W, source.ref, 0, prior=analytic)


def test_fine_tuning_starts_from_the_first_objects_network_in_its_normalisation():
    tiny = TrainingProtocol(epochs_count=1, train_steps_count=5)
    source = load_training_data([FIXTURE], LearnerConfig(protocol=tiny), filtered=False)
    base = train_net(N1, source.split, LearnerConfig(protocol=tiny), 0, source.ref)
    net = PushNet(N1)
    load_layers(net, base.artifact)
    _, weights = net_layers(net)
    assert all(np.allclose(weights[k], base.artifact.weights[k], atol=1e-6) for k in weights)
    few = Split(*(_changed(source.split.validation).subset(np.arange(30)) for _ in range(3)))
    tuned = train_net(N1, few, LearnerConfig(protocol=tiny), 1, source.ref, init=base.artifact)
    assert tuned.artifact.manifest.normalisation == base.artifact.manifest.normalisation  # A's scaling kept
    with pytest.raises(ValueError, match="is not a N2 of the same shape"):
        load_layers(PushNet(N2), base.artifact)
