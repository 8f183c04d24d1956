"""The search space of thesis table 3.2, the trial score of the thesis 5.2.2 fixes, and the worker shares."""

import math

import optuna
import pytest

from services.learner.search import suggest_spec, trial_score, worker_shares


def test_the_space_is_thesis_table_3_2() -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    specs = []

    def objective(trial: optuna.Trial) -> float:
        specs.append(suggest_spec(trial))
        return 0.0

    optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)).optimize(objective, n_trials=300)
    assert {s.optimizer for s in specs} == {"adam", "nadam", "rmsprop"}
    assert {s.input_activation for s in specs} == {"linear", "tanh", "relu"}
    assert {len(s.hidden) for s in specs} == {1, 2, 3, 4}
    lrs = [s.learning_rate for s in specs]
    assert 0.001 * math.exp(-0.5) <= min(lrs) and max(lrs) <= 0.001 * math.exp(0.5)
    l2s = [s.l2 for s in specs]
    assert 0.0007 * math.exp(-1.3) <= min(l2s) and max(l2s) <= 0.0007 * math.exp(1.3)
    layers = [layer for s in specs for layer in s.hidden]
    assert {layer.units for layer in layers} == {2**k for k in range(4, 11)}
    assert all(0 <= layer.dropout <= 0.5 for layer in layers)
    assert {layer.activation for layer in layers} == {"linear", "tanh", "relu"}


def test_a_trial_scores_its_mean_run_and_pays_for_overfitting() -> None:
    assert trial_score([0.010, 0.012], [0.011, 0.013], 0.5) == pytest.approx(0.011)  # no gap, no penalty
    assert trial_score([0.010, 0.012], [0.006, 0.008], 0.5) == pytest.approx(0.011 + 0.5 * 0.004)


def test_worker_shares_add_up() -> None:
    assert worker_shares(600, 2) == [300, 300]
    assert worker_shares(7, 3) == [3, 2, 2]
    assert sum(worker_shares(5, 8)) == 5


def test_a_study_is_refused_for_other_data_or_another_split(tmp_path) -> None:
    """The report loaded a searched model by study name alone; now a study records what it was searched on."""
    import optuna
    import pytest

    from services.learner.search import SIGNATURE_ATTR, check_signature

    study = optuna.create_study(study_name="s", storage=f"sqlite:///{tmp_path / 's.db'}")
    signature = {"data_sha256": "ab" * 32, "filtered": False, "split_seed": 0, "test_ratio": 0.2,
                 "validation_ratio": 0.2, "sizes": [256, 64, 80]}  # fmt: skip
    check_signature(study, signature)  # a new study: recorded
    assert study.user_attrs[SIGNATURE_ATTR] == signature
    check_signature(study, dict(signature))  # the same data: fine
    with pytest.raises(ValueError, match=r"other data or another split \(data_sha256: study 'abab"):
        check_signature(study, {**signature, "data_sha256": "cd" * 32})
    with pytest.raises(ValueError, match="split_seed: study 0, here 1"):
        check_signature(study, {**signature, "split_seed": 1})
    old = optuna.create_study(study_name="old", storage=f"sqlite:///{tmp_path / 's.db'}")
    old.enqueue_trial({"x": 1.0})
    with pytest.raises(ValueError, match="records no data signature"):
        check_signature(old, signature)
