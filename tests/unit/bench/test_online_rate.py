"""`bench explore --online-pushes`'s pieces: the two labs it derives (the learner off; on and following the
robot's dataset), the versions read back from a session log, and the figures judged on them."""

from __future__ import annotations

from pathlib import Path

from lab_config import load_lab_config
from protocols import codec, topics
from protocols.mcap_log import SessionLogWriter
from protocols.message_examples import EXAMPLES
from protocols.messages import LearningProgress
from services.tools.exploration.exploration_run import ExploreOutcome
from services.tools.exploration.farm import write_robot_labs
from services.tools.exploration.online_rate import OnlineRate, learning_lab, logged_versions, without_learner_lab


def _outcome(sessions: list[Path], samples: int, steady_s: float) -> ExploreOutcome:
    return ExploreOutcome(samples, samples, samples, steady_s, {}, sessions)


def test_the_learning_lab_trains_online_on_the_robots_dataset_and_the_baseline_has_no_learner(tmp_path: Path) -> None:
    base = load_lab_config()
    learning = learning_lab(base, tmp_path / "learning")
    dataset = tmp_path / "data"
    (robot,) = write_robot_labs(learning, tmp_path / "labs", [20], dataset_dir=dataset)
    learner = robot.lab.services["learner"]
    assert learner.enabled and learner.online.dataset_dir == str(dataset.resolve())  # type: ignore[attr-defined]
    assert Path(learner.models_dir).parent == (tmp_path / "learning").resolve()  # type: ignore[attr-defined]
    baseline = without_learner_lab(base, tmp_path / "without")
    assert "learner" not in baseline.enabled_services()
    assert baseline.services["explorer"] == base.services["explorer"], "the same explorer both times"


def test_the_versions_come_from_the_session_log_and_the_ratio_is_with_over_without(tmp_path: Path) -> None:
    session = tmp_path / "session"
    session.mkdir()
    example = EXAMPLES[LearningProgress]
    assert isinstance(example, LearningProgress)
    key = topics.LEARNER_PROGRESS.key("lab1")
    with open(session / "s.mcap", "wb") as stream:
        writer = SessionLogWriter(stream)
        for i, seconds in enumerate((20.0, 25.0)):
            version = example.model_copy(update={"model_id": f"v{i}", "training_s": seconds})
            writer.write(key, codec.encode(version), 1_000 + i)
        writer.write(topics.HEARTBEAT.key("lab1", "learner"), codec.encode(EXAMPLES[topics.HEARTBEAT.model]), 5_000)
        writer.finish()
    with_learning = _outcome([session], 100, 90.0)
    versions = logged_versions(with_learning)
    assert [v.model_id for v in versions] == ["v0", "v1"]
    rate = OnlineRate(_outcome([], 100, 81.0), with_learning, versions)
    assert rate.ratio == 81.0 / 90.0 and rate.training_s == 45.0 and rate.busy_fraction == 0.5
    assert OnlineRate(_outcome([], 100, 0.0), with_learning, versions).ratio == 0.0  # no baseline: no figure
