"""`pushlab bench explore --online`: one robot's full pipeline with the learner training online on the dataset
it writes, next to the same exploration (same seed, same pushes, same explorer strategy) without a learner, in
one run: issue 26 asks that training slow the lab's pushes by no more than 15 %. The learner runs as the lab's
`[services.learner.online]` block says (model, versions' cadence, the trainer's priority); how much of the
exploration the trainer was at work is read back from the session log's `learner/progress`."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import tomli_w

from lab_config import LabConfig, load_lab_config
from protocols import codec, topics
from protocols.mcap_log import read_bus_messages
from protocols.messages import LearningProgress
from services.tools.exploration.exploration_run import ExploreOutcome


@dataclass(frozen=True)
class OnlineRate:
    without: ExploreOutcome
    with_learning: ExploreOutcome
    versions: list[LearningProgress]

    @property
    def ratio(self) -> float:
        """Pushes per hour with online training over without (1.0: training costs the lab nothing)."""
        base = self.without.pushes_per_hour
        return self.with_learning.pushes_per_hour / base if base else 0.0

    @property
    def training_s(self) -> float:
        return sum(v.training_s for v in self.versions)

    @property
    def busy_fraction(self) -> float:
        """The trainer's time at work over the exploration's steady time (versions finished in it)."""
        steady = self.with_learning.steady_s
        return min(1.0, self.training_s / steady) if steady > 0 else 0.0


def learning_lab(lab: LabConfig, folder: Path) -> LabConfig:
    """`lab` with its learner on and learning online (the dataset is set per robot by the farm), its models under
    `folder`; written there and loaded back (a bad derivation fails here, named)."""
    raw = tomllib.loads(Path(lab.source).read_text())
    learner = raw.setdefault("services", {}).setdefault("learner", {})
    learner.update(enabled=True, models_dir=str((folder / "models").resolve()))
    learner.setdefault("online", {})
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "lab-learning.toml"
    path.write_text(tomli_w.dumps(raw))
    return load_lab_config(path)


def without_learner_lab(lab: LabConfig, folder: Path) -> LabConfig:
    """`lab` with no learner process (the baseline's lab)."""
    raw = tomllib.loads(Path(lab.source).read_text())
    raw.setdefault("services", {}).setdefault("learner", {})["enabled"] = False
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "lab-without-learner.toml"
    path.write_text(tomli_w.dumps(raw))
    return load_lab_config(path)


def logged_versions(outcome: ExploreOutcome) -> list[LearningProgress]:
    """The online versions the learner reported during the exploration, from its session logs."""
    suffix = f"/{topics.LEARNER_PROGRESS.service}/{topics.LEARNER_PROGRESS.name}"
    versions = []
    for session in outcome.sessions:
        for path in sorted(Path(session).glob("*.mcap")):
            versions += [codec.decode(LearningProgress, m.payload) for m in read_bus_messages(path)
                         if m.key.endswith(suffix)]  # fmt: skip
    return versions
