"""The lab of `pushlab demo`, derived from a lab_config file: every service a process (recorder, sim, robot,
camera, explorer, learner, planner), the sim as fast as it can go with its process noise on, the session,
dataset and models in one folder, and the demo's wall on the table's obstacle list but off the table until the
planning part (the simulated person puts it there after exploring, as one would in a real lab)."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from lab_config import LabConfig, load_lab_config

#: the wall the demo's box goes round (the planner bench's `around_obstacle` scenario): table frame, metres
WALL_VERTICES_M = [[-0.03, -0.22], [0.03, -0.22], [0.03, -0.02], [-0.03, -0.02]]
WALL_HEIGHT_M = 0.06  # below the box tag (11.2 cm): the camera sees the tag past it
START_POSE = (-0.22, -0.06, 0.0)
GOAL_POSE = (0.22, -0.06, 0.0)


@dataclass(frozen=True)
class DemoSize:
    """How much the demo does: pushes explored and the training protocol (thesis 3.3.3: 20 x 500)."""

    pushes: int
    epochs: int
    train_steps: int
    curve_sizes: tuple[int, ...]  # learning-curve training-set sizes (empty: no curve)
    floor_pushes: int  # noise floor: pushes repeated from one start
    floor_repeats: int


#: 1,000 pushes: 397 s on a fresh clone here (12,500 pushes/h while exploring); --quick: about 100 s
SIZES = {
    "default": DemoSize(
        pushes=1000, epochs=20, train_steps=500, curve_sizes=(50, 150, 400), floor_pushes=6, floor_repeats=5
    ),
    "quick": DemoSize(pushes=120, epochs=4, train_steps=200, curve_sizes=(), floor_pushes=2, floor_repeats=3),
}


@dataclass(frozen=True)
class DemoPaths:
    out: Path

    @property
    def lab_file(self) -> Path:
        return self.out / "lab.toml"

    @property
    def dataset(self) -> Path:
        return self.out / "dataset"

    @property
    def models(self) -> Path:
        return self.out / "models"

    @property
    def report(self) -> Path:
        return self.out / "report.html"

    @property
    def figures(self) -> Path:
        return self.out / "figures"


def demo_raw_config(raw: dict[str, Any], paths: DemoPaths, size: DemoSize) -> dict[str, Any]:
    pushes = size.pushes
    out = copy.deepcopy(raw)
    out["lab"]["runs_dir"] = str(paths.out.resolve())
    cell = out.setdefault("cell", {})
    cell["obstacles"] = [{"vertices_m": WALL_VERTICES_M, "height_m": WALL_HEIGHT_M}]
    services = out.setdefault("services", {})
    for name in ("recorder", "sim", "robot", "camera"):
        if not services.get(name, {}).get("enabled", True):
            raise ValueError(f"the demo needs [services.{name}] enabled")
    sim = services.setdefault("sim", {})
    sim["real_time_factor_ratio"] = 0.0  # as fast as it can go: the physics is the same, only sooner
    sim["obstacles_on_table"] = False  # put there after exploring (sim/place_obstacles)
    sim.setdefault("camera", {})["frame_rate_hz"] = 0.0  # frames when pushes and localisations ask for them
    # the explorer pushes where the online model is unsure and ends when the learner's stopping rule holds (or
    # at the cap); the learner trains an ensemble on the dataset as it grows (issue 26), at nice +10 rather than
    # SCHED_IDLE: on 2 busy cores an idle-priority trainer finishes too few versions for the rule to judge
    services.setdefault("explorer", {}).update(
        enabled=True, dataset_dir=str(paths.dataset.resolve()), robot_id="r0", pushes_count=pushes,
        strategy="uncertainty", stop_when_learned=True,
    )  # fmt: skip
    learner = services.setdefault("learner", {})
    learner.update(enabled=True, models_dir=str(paths.models.resolve()), scan_period_s=0.5)
    learner.setdefault("online", {}).update(dataset_dir=str(paths.dataset.resolve()), model="ensemble",
                                            idle_priority=False)  # fmt: skip
    learner.setdefault("protocol", {}).update(epochs_count=size.epochs, train_steps_count=size.train_steps)
    services.setdefault("planner", {}).update(enabled=True, model_dir="")
    return out


def write_demo_lab(base: LabConfig, paths: DemoPaths, size: DemoSize) -> LabConfig:
    """The demo's lab_config written into the demo folder and loaded back (a bad derivation fails here)."""
    raw = tomllib.loads(Path(base.source).read_text())
    paths.out.mkdir(parents=True, exist_ok=True)
    paths.lab_file.write_text(tomli_w.dumps(demo_raw_config(raw, paths, size)))
    return load_lab_config(paths.lab_file)
