"""Which push model the planner uses: a given artifact folder, the newest artifact in the learner's models_dir,
or (for benchmarks and reports on a fresh clone) N2 trained on the dataset fixture the repository ships."""

from __future__ import annotations

from pathlib import Path

from lab_config import LabConfig
from protocols.push_predictor import PushPredictor
from services.planner.push_controls import ControlMap
from services.planner.push_rollouts import PushModel

#: 400 protocol-2 pushes from the sim, in the repository (datasets/README.md)
FIXTURE_DATASET = Path(__file__).resolve().parents[2] / "datasets" / "fixtures" / "protocol2-400"


def newest_artifact(models_dir: Path) -> Path:
    from services.learner.model_shelf import ModelShelf

    shelf = ModelShelf(models_dir)
    shelf.scan()
    return shelf.get("").folder


def train_fixture_model(out: Path, name: str = "N2", seed: int = 0) -> Path:
    """`name` trained on the fixture dataset (N2: about 10 s here), saved under `out`; an artifact already
    there for the same data and seed is used as it is."""
    import torch

    from services.learner.config import LearnerConfig
    from services.learner.model_runs import save_model, train_model
    from services.learner.training_data import load_training_data

    cfg = LearnerConfig()
    data = load_training_data([FIXTURE_DATASET], cfg, filtered=False)
    model_id = f"{name}-{data.ref.sha256[:8]}u-s{seed}"
    if (out / model_id).is_dir():
        return out / model_id
    torch.set_num_threads(1)
    return save_model(train_model(name, data, cfg, seed), out, {})


def push_model(lab: LabConfig, artifact: Path, cache_size: int = 100_000) -> PushModel:
    """The artifact as a model in the planner's control space (thesis 3.4.1)."""
    from services.planner.config import PlannerConfig

    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    controls = ControlMap(lab.cell.box.footprint, cfg.push_angle_limit_rad, cfg.push_distance_range_m)
    return PushModel(PushPredictor.load(artifact, cache_size), controls)
