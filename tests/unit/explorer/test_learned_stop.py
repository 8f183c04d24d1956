"""An exploration ended by the learner's stopping rule: the line that says why, with the curve, and the stop note
beside the dataset's parts that tells `pushlab explore` the robot is done before its quota."""

from __future__ import annotations

from pathlib import Path

from lab_config import DEFAULT_CONFIG, load_lab_config
from protocols import push_dataset
from protocols.message_examples import EXAMPLES
from protocols.messages import LearningProgress
from services.explorer.node import stopped_by_learning
from services.tools.exploration.exploration_run import explorer_finished
from services.tools.exploration.farm import RobotLab


def test_the_stop_line_names_the_rule_and_the_curve() -> None:
    example = EXAMPLES[LearningProgress]
    assert isinstance(example, LearningProgress)
    curve = [
        example.model_copy(update={"pushes_seen": 300, "validation_se2_m": 0.0091}),
        example.model_copy(update={"pushes_seen": 400, "validation_se2_m": 0.0090, "stale_count": 3,
                                   "validation_noise_m": 0.0004, "learning_stopped": True}),
    ]  # fmt: skip
    line = stopped_by_learning(400, curve)
    assert line.startswith("learning stopped at 400 samples: 3 versions without beating")
    assert "0.40 mm" in line and "300: 9.1, 400: 9.0" in line


def test_a_stop_note_finishes_a_robot_before_its_quota_once_its_journal_is_flushed(tmp_path: Path) -> None:
    lab = load_lab_config(DEFAULT_CONFIG)
    robot = RobotLab("r0", lab, tmp_path / "lab.toml")
    folder = tmp_path / "d"
    (folder / push_dataset.SAMPLES_DIR).mkdir(parents=True)
    counts = {"robot_r0": 3}
    assert not explorer_finished(folder, robot, counts)  # 3 of its 100
    push_dataset.write_stop_note(folder, "r0", "learning stopped at 3 samples:\nthe rule")
    assert push_dataset.read_stop_note(folder, "r0") == "learning stopped at 3 samples: the rule"
    assert explorer_finished(folder, robot, counts)
    push_dataset.journal_file(folder, "r0").write_text('{"torn"')  # rows not yet in a part: not yet
    assert not explorer_finished(folder, robot, counts)
    assert push_dataset.read_stop_note(folder, "r1") is None
