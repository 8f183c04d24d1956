"""Online learning on a growing dataset (the fixture's pushes appended a hundred at a time): each push's part is
fixed by its id, a version is trained when due, kept only when it validates better, and a learner started again
goes on from the versions on disk."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import torch

from protocols import model_artifact as ma
from protocols import push_dataset
from services.learner.config import LearnerConfig, OnlineConfig, TrainingProtocol, UncertaintyConfig
from services.learner.features import stable_parts
from services.learner.online_learning import ONLINE_PUSHES, OnlineLearner

FIXTURE = Path(__file__).parents[3] / "datasets" / "fixtures" / "protocol2-400"


def _growing(tmp_path: Path) -> tuple[Path, list]:
    folder = tmp_path / "growing"
    folder.mkdir()
    shutil.copy(FIXTURE / push_dataset.CARD_FILE, folder / push_dataset.CARD_FILE)
    return folder, push_dataset.read_samples(FIXTURE)


def _cfg(tmp_path: Path, model: str = "N1", **online: object) -> LearnerConfig:
    return LearnerConfig(
        models_dir=str(tmp_path / "models"),
        protocol=TrainingProtocol(epochs_count=2, train_steps_count=40),
        uncertainty=UncertaintyConfig(ensemble_members_count=2),
        online=OnlineConfig(dataset_dir=str(tmp_path / "growing"), model=model, first_after_count=100,
                            every_count=100, **online),  # type: ignore[arg-type]
    )  # fmt: skip


def test_a_pushs_part_is_fixed_by_its_id_however_the_dataset_grows() -> None:
    ids = tuple(f"r0-{n:06d}" for n in range(2000))
    parts = stable_parts(ids, 0.2, 0.2, seed=0)
    assert (stable_parts(ids[:300], 0.2, 0.2, seed=0) == parts[:300]).all()
    shares = [float((parts == k).mean()) for k in (0, 1, 2)]
    assert np.allclose(shares, [0.2, 0.16, 0.64], atol=0.03)
    assert (stable_parts(ids, 0.2, 0.2, seed=1) != parts).any()  # the seed still chooses


def test_versions_come_when_due_are_kept_only_when_better_and_a_restart_goes_on(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    folder, samples = _growing(tmp_path)
    cfg = _cfg(tmp_path)
    learner = OnlineLearner(cfg, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[:60], writer="r0")
    assert not learner.due(60, 0.0)  # first_after_count
    push_dataset.append_samples(folder, samples[60:150], writer="r0")
    assert learner.due(150, 0.0)
    first = learner.train_version(0.0)
    p = first.progress
    assert p.accepted and first.folder is not None and p.pushes_seen == 150 and p.reason == "the first version"
    assert p.train_count + p.validation_count + p.test_count == 150 and p.probe_spread_m is None  # a point model
    assert not learner.due(200, 1.0) and learner.due(250, 1.0)
    assert learner.due(151, 1.0 + cfg.online.every_s)  # or enough time with a new push
    push_dataset.append_samples(folder, samples[150:260], writer="r0")
    second = learner.train_version(2.0)
    q = second.progress
    assert q.pushes_seen == 260 and (second.folder is not None) == q.accepted
    if q.accepted:
        assert q.best_validation_se2_m == q.validation_se2_m and "better" in q.reason
    else:
        assert q.best_validation_se2_m <= q.validation_se2_m and "kept back" in q.reason
    written = sorted(Path(cfg.models_dir).glob("*/model.json"))
    assert len(written) == 1 + int(q.accepted)

    again = OnlineLearner(cfg, folder, Path(cfg.models_dir))  # a learner started again
    assert again.last_count == (260 if q.accepted else 150) and again.best is not None
    assert again.best.model_id == (second.progress.model_id if q.accepted else p.model_id)
    metrics = again.best.artifact.manifest.metrics
    assert metrics[ONLINE_PUSHES] == again.last_count and metrics["test_se2_m"] > 0


def test_replace_worse_keeps_every_version_and_an_ensemble_reports_its_spread(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    folder, samples = _growing(tmp_path)
    cfg = _cfg(tmp_path, model="ensemble", replace_worse=True)
    learner = OnlineLearner(cfg, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[:120], writer="r0")
    first = learner.train_version(0.0).progress
    push_dataset.append_samples(folder, samples[120:240], writer="r0")
    second = learner.train_version(1.0).progress
    assert first.accepted and second.accepted
    assert first.probe_spread_m is not None and first.probe_spread_m > 0 and second.probe_spread_m is not None
    assert len(list(Path(cfg.models_dir).glob("*/model.json"))) == 2


def test_a_version_starts_from_the_announced_one_and_one_of_another_shape_is_trained_from_scratch(
    tmp_path: Path,
) -> None:
    torch.set_num_threads(1)
    folder, samples = _growing(tmp_path)
    cfg = _cfg(tmp_path, model="ensemble")
    learner = OnlineLearner(cfg, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[:120], writer="r0")
    first = learner.train_version(0.0).progress
    push_dataset.append_samples(folder, samples[120:240], writer="r0")
    version = learner.train_version(1.0)
    second = version.progress
    assert first.warm_start_from == "" and second.warm_start_from == first.model_id
    assert "from scratch" not in second.reason
    if version.folder is not None:  # kept: its manifest says where it started and how long it trained
        training = ma.load_artifact(version.folder).manifest.training
        assert training["warm_start_from"] == first.model_id and training["protocol"]["epochs_count"] == 1
    # the config changed under a learner started again: its announced ensemble has 2 members, this one wants 3
    more = cfg.model_copy(update={"uncertainty": UncertaintyConfig(ensemble_members_count=3)})
    again = OnlineLearner(more, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[240:360], writer="r0")
    third = again.train_version(2.0).progress
    assert third.warm_start_from == "" and "trained from scratch: model " in third.reason
    assert "is not an ensemble of 3 members: 2" in third.reason
    cold = _cfg(tmp_path / "cold", model="ensemble", warm_start=False)
    (tmp_path / "cold").mkdir()
    cold = cold.model_copy(update={"online": cold.online.model_copy(update={"dataset_dir": str(folder)})})
    learner = OnlineLearner(cold, folder, Path(cold.models_dir))
    assert learner.train_version(0.0).progress.warm_start_from == ""
    push_dataset.append_samples(folder, samples[360:], writer="r0")
    assert learner.train_version(1.0).progress.warm_start_from == ""


def test_learning_stops_after_versions_that_do_not_beat_the_announced_one_by_more_than_the_noise(
    tmp_path: Path,
) -> None:
    torch.set_num_threads(1)
    folder, samples = _growing(tmp_path)
    # from scratch each time: a warm start would go on optimising on the same pushes (what this test is not about)
    cfg = _cfg(tmp_path, stop_after_versions_count=2, stop_margin_se=1.0, warm_start=False)
    learner = OnlineLearner(cfg, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[:200], writer="r0")
    curve = [learner.train_version(0.0).progress]
    for n in (201, 202):  # one push more each: nothing a model could learn from
        push_dataset.append_samples(folder, samples[n - 1 : n], writer="r0")
        curve.append(learner.train_version(float(n)).progress)
    assert [p.stale_count for p in curve] == [0, 1, 2]
    assert [p.learning_stopped for p in curve] == [False, False, True]
    assert all(p.validation_noise_m > 0 for p in curve)


def test_the_se2_spread_of_a_covariance_weighs_yaw_as_the_se2_distance_does() -> None:
    import pytest

    from protocols.model_uncertainty import se2_spreads

    cov = np.diag([0.003**2, 0.004**2, 0.02**2])[None]
    assert se2_spreads(cov, 0.5) == pytest.approx([0.005 + 0.5 * 0.02])
    with pytest.raises(ValueError, match=r"\(n, 3, 3\)"):
        se2_spreads(np.zeros((2, 3)), 0.5)


def test_a_corrupt_part_or_too_few_pushes_is_an_error_that_names_it_and_changes_nothing(tmp_path: Path) -> None:
    import pytest

    from services.learner.features import FeatureError

    folder, samples = _growing(tmp_path)
    cfg = _cfg(tmp_path)
    learner = OnlineLearner(cfg, folder, Path(cfg.models_dir))
    push_dataset.append_samples(folder, samples[:3], writer="r0")
    with pytest.raises(FeatureError, match="too few"):
        learner.train_version(0.0)
    (folder / push_dataset.SAMPLES_DIR / "part-r0-000001.parquet").write_bytes(b"not parquet")
    with pytest.raises(push_dataset.DatasetFormatError, match="part-r0-000001"):
        learner.train_version(0.0)
    assert learner.best is None and learner.last_count is None and not Path(cfg.models_dir).exists()
