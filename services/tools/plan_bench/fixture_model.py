"""The model benchmarks, reports and tests plan with on a fresh clone: N2 (or another thesis model) trained on the
dataset fixture the repository ships."""

from __future__ import annotations

from pathlib import Path

#: 400 protocol-2 pushes from the sim, in the repository (datasets/README.md)
FIXTURE_DATASET = Path(__file__).resolve().parents[3] / "datasets" / "fixtures" / "protocol2-400"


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
