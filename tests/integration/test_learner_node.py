"""The learner node as a process on the bus: an artifact written into models_dir is announced once (a broken one is
reported, not fatal; a restarted learner announces only what is new), predictions over `learner/predict` equal the
artifact's own (a pose model's with the request's box poses), and bad queries get errors that name what is wrong."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import torch

from protocols import topics
from protocols.bus import BusError
from protocols.messages import LogEvent, ModelAnnouncement, PredictRequest
from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.model_runs import save_model, train_model
from services.learner.probabilistic import with_constant_covariance
from services.learner.training_data import load_training_data
from services.runtime.service_processes import service_process, throwaway_lab
from tests.helpers import trainer_processes, wait_for

FIXTURE = Path(__file__).parents[2] / "datasets" / "fixtures" / "protocol2-400"


def test_models_are_announced_and_answer_predictions(tmp_path: Path) -> None:
    models = tmp_path / "models"
    sections = f'[services.learner]\nmodels_dir = "{models}"\nscan_period_s = 0.2\n'
    announced: list[ModelAnnouncement] = []
    events: list[LogEvent] = []
    lock = threading.Lock()
    with throwaway_lab("learnertest", sections, tmp_path) as (_lab, bus, path):
        bus.subscribe(topics.MODEL, lambda m, k: (lock.acquire(), announced.append(m), lock.release()))
        bus.subscribe(topics.EVENT, lambda m, k: (lock.acquire(), events.append(m), lock.release()), service="learner")
        with service_process(path, bus, "learner", tmp_path / "learner.log"):
            torch.set_num_threads(1)
            cfg = LearnerConfig(protocol=TrainingProtocol(epochs_count=2, train_steps_count=50))
            data = load_training_data([FIXTURE], cfg, filtered=False)
            trained = train_model("N1", data, cfg, seed=0)
            folder = save_model(trained, models, {"test_se2_m": 0.01})
            (models / "broken").mkdir()
            (models / "broken" / "model.json").write_text("{not json")
            wait_for(lambda: [a for a in announced if a.model_id == trained.artifact.manifest.model_id], 20,
                     "the model's announcement")  # fmt: skip
            wait_for(lambda: [e for e in events if e.event == "model_unreadable" and "broken" in e.message], 20,
                     "the broken artifact reported")  # fmt: skip
            ann = next(a for a in announced if a.model_id == trained.artifact.manifest.model_id)
            assert Path(ann.artifact_path) == folder.resolve() and ann.architecture == "N1"
            pushes = data.split.test.x[:25]
            reply = bus.query(
                topics.PREDICT, PredictRequest(pushes=tuple(tuple(map(float, r)) for r in pushes)), timeout_s=10
            )
            assert reply.model_id == ann.model_id  # '' asks for the newest
            assert np.array(reply.transforms) == pytest.approx(PushPredictor.load(folder).predict(pushes), abs=1e-9)
            with pytest.raises(BusError, match="no model 'nope'"):
                bus.query(topics.PREDICT, PredictRequest(model_id="nope", pushes=((0.0,) * 5,)), timeout_s=10)
            with pytest.raises(ValueError, match="finite"):
                PredictRequest(pushes=((float("nan"),) * 5,))  # NaN cannot even be sent
            # a model with uncertainty answers with a covariance per push; a point model refuses to, naming itself
            sure = with_constant_covariance(trained, data.split.validation)
            sure_folder = save_model(sure, models, {})
            wait_for(lambda: [a for a in announced if a.model_id == sure.artifact.manifest.model_id], 20,
                     "the constant-covariance model's announcement")  # fmt: skip
            rows = tuple(tuple(map(float, r)) for r in pushes)
            reply = bus.query(topics.PREDICT, PredictRequest(model_id=sure.artifact.manifest.model_id, pushes=rows,
                                                             with_covariance=True), timeout_s=10)  # fmt: skip
            mean, cov = PushPredictor.load(sure_folder).predict_distribution(pushes)
            assert np.array(reply.transforms) == pytest.approx(mean, abs=1e-12)
            assert np.array(reply.covariances).reshape(-1, 3, 3) == pytest.approx(cov, rel=1e-12)
            assert reply.tail_dof == sure.artifact.tail_dof  # the law around the mean: Student-t or None (Gaussian)
            with pytest.raises(BusError, match=f"model {ann.model_id} has no uncertainty"):
                bus.query(topics.PREDICT, PredictRequest(model_id=ann.model_id, pushes=rows, with_covariance=True),
                          timeout_s=10)  # fmt: skip
            # a model that takes the box's pose: the request's box_poses are its last inputs; without them, refused
            posed = train_model("N1", data.with_pose(), cfg, seed=0)
            posed_folder = save_model(posed, models, {})
            posed_id = posed.artifact.manifest.model_id
            wait_for(lambda: [a for a in announced if a.model_id == posed_id], 20, "the pose model's announcement")
            starts = data.split.test.start[:25]
            reply = bus.query(topics.PREDICT, PredictRequest(model_id=posed_id, pushes=rows, box_poses=tuple(
                tuple(map(float, p)) for p in starts)), timeout_s=10)  # fmt: skip
            expected = PushPredictor.load(posed_folder).predict(data.with_pose().split.test.x[:25])
            assert np.array(reply.transforms) == pytest.approx(expected, abs=1e-9)
            with pytest.raises(BusError, match=f"model {posed_id} takes the box's pose: give box_poses"):
                bus.query(topics.PREDICT, PredictRequest(model_id=posed_id, pushes=rows), timeout_s=10)
        before = [a.model_id for a in announced]
        with service_process(path, bus, "learner", tmp_path / "learner-2.log"):  # a restart on the same folder
            later = save_model(train_model("B0", data, cfg, seed=1), models, {"test_se2_m": 0.02})
            wait_for(lambda: [a for a in announced if Path(a.artifact_path) == later.resolve()], 20,
                     "the model written after the restart announced")  # fmt: skip
            reply = bus.query(topics.PREDICT, PredictRequest(model_id=ann.model_id, pushes=rows), timeout_s=10)
            assert reply.model_id == ann.model_id, "the restarted learner serves its predecessor's models"
    # one publisher, in order: a version announced again would have come before the new one
    assert [a.model_id for a in announced] == [*before, later.name], "a restarted learner announced a version again"


def test_online_learning_follows_a_growing_dataset_and_announces_the_versions_it_keeps(tmp_path: Path) -> None:
    import shutil

    from protocols import push_dataset
    from protocols.messages import LearningProgress

    models, dataset = tmp_path / "models", tmp_path / "growing"
    dataset.mkdir()
    shutil.copy(FIXTURE / push_dataset.CARD_FILE, dataset / push_dataset.CARD_FILE)
    samples = push_dataset.read_samples(FIXTURE)
    sections = (
        f'[services.learner]\nmodels_dir = "{models}"\nscan_period_s = 0.2\n'
        "[services.learner.protocol]\nepochs_count = 2\ntrain_steps_count = 40\n"
        f'[services.learner.online]\ndataset_dir = "{dataset}"\nmodel = "N1"\nfirst_after_count = 100\n'
        "every_count = 100\nidle_priority = false\n"  # nice +10: the test waits on the versions, not the priority
    )
    progress: list[LearningProgress] = []
    announced: list[ModelAnnouncement] = []
    lock = threading.Lock()
    with throwaway_lab("onlinetest", sections, tmp_path) as (_lab, bus, path):
        bus.subscribe(topics.LEARNER_PROGRESS, lambda m, k: (lock.acquire(), progress.append(m), lock.release()))
        bus.subscribe(topics.MODEL, lambda m, k: (lock.acquire(), announced.append(m), lock.release()))
        with service_process(path, bus, "learner", tmp_path / "learner.log"):
            push_dataset.append_samples(dataset, samples[:60], writer="r0")  # below first_after_count
            push_dataset.append_samples(dataset, samples[60:120], writer="r0")
            wait_for(lambda: len(progress) >= 1, 90, "the first online version's progress")
            first = progress[0]
            assert first.accepted and first.pushes_seen == 120 and first.architecture == "N1"
            wait_for(lambda: [a for a in announced if a.model_id == first.model_id], 20, "its announcement")
            push_dataset.append_samples(dataset, samples[120:230], writer="r0")
            wait_for(lambda: len(progress) >= 2, 90, "the second version's progress")
            second = progress[1]
            assert second.pushes_seen == 230 and second.model_id != first.model_id
            if second.accepted:
                wait_for(lambda: [a for a in announced if a.model_id == second.model_id], 20, "its announcement")
            else:  # kept back: written nowhere, so never announced
                assert second.model_id not in {a.model_id for a in announced}, second.reason
                assert not (models / second.model_id).exists()
    assert len({a.model_id for a in announced}) == len(announced), "a version announced twice"


def test_a_learner_killed_mid_training_leaves_no_trainer_no_half_version_and_its_successor_goes_on(tmp_path) -> None:
    import shutil

    import psutil

    from protocols import model_artifact as ma
    from protocols import push_dataset
    from protocols.messages import LearningProgress

    models, dataset = tmp_path / "models", tmp_path / "growing"
    dataset.mkdir()
    shutil.copy(FIXTURE / push_dataset.CARD_FILE, dataset / push_dataset.CARD_FILE)
    push_dataset.append_samples(dataset, push_dataset.read_samples(FIXTURE)[:150], writer="r0")
    sections = (
        f'[services.learner]\nmodels_dir = "{models}"\nscan_period_s = 0.2\n'
        "[services.learner.protocol]\nepochs_count = 20\ntrain_steps_count = 300\n"  # long enough to be killed in
        f'[services.learner.online]\ndataset_dir = "{dataset}"\nmodel = "N1"\nfirst_after_count = 100\n'
        "idle_priority = false\n"  # nice +10: at SCHED_IDLE a loaded suite left the successor 100 s to train
    )
    progress: list[LearningProgress] = []
    lock = threading.Lock()
    with throwaway_lab("onlinekill", sections, tmp_path) as (_lab, bus, path):
        bus.subscribe(topics.LEARNER_PROGRESS, lambda m, k: (lock.acquire(), progress.append(m), lock.release()))
        with service_process(path, bus, "learner", tmp_path / "learner-1.log") as first:
            found = wait_for(lambda: trainer_processes(first.pid), 30, "the learner's trainer at work")
            trainer = found[0] if isinstance(found, list) else None
            assert trainer is not None
            first.kill()  # SIGKILL, mid-training
            first.wait(timeout=10)

            def trainer_gone() -> bool:
                try:
                    return trainer.status() == psutil.STATUS_ZOMBIE
                except psutil.NoSuchProcess:
                    return True

            wait_for(trainer_gone, 10, "the trainer ended with its learner (no orphan writes a version)")
        killed_during = list(progress)
        for folder in [p for p in models.iterdir() if p.is_dir()] if models.exists() else []:
            ma.load_artifact(folder)  # every folder a whole model: none half-written
        with service_process(path, bus, "learner", tmp_path / "learner-2.log"):
            wait_for(
                lambda: len(progress) > len(killed_during), 240, "the restarted learner's version"
            )  # 108 s seen at SCHED_IDLE
            again = progress[len(killed_during)]
        assert again.pushes_seen == 150
        assert again.model_id not in {p.model_id for p in killed_during if p.accepted}, "a version trained twice"
