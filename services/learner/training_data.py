"""Push datasets into training data: read (protocols.push_dataset), features, the optional failed-attempts filter,
the seeded split, and the data reference an artifact records (which datasets, their content hash, rows)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.push_geometry import Footprint
from services.learner.config import LearnerConfig
from services.learner.features import FeatureError, PushData, Split, moved, push_data, split


@dataclass(frozen=True)
class TrainingData:
    split: Split
    ref: ma.DataRef
    footprint: Footprint
    filtered: bool
    dropped_count: int  # by the filter


def load_training_data(datasets: list[Path], cfg: LearnerConfig, filtered: bool) -> TrainingData:
    if not datasets:
        raise FeatureError("no dataset given")
    parts, names, hashes, footprints = [], [], [], set()
    for folder in datasets:
        card = push_dataset.read_card(folder)
        table = push_dataset.read_table(folder)
        parts.append(push_data(table))
        names.append(card.name)
        hashes.append(push_dataset.content_hash(table))
        box = card.config.get("box", {})
        if "length_m" in box and "width_m" in box:
            footprints.add((float(box["length_m"]), float(box["width_m"])))
    if len(footprints) != 1:
        found = sorted(footprints) or "none"
        raise FeatureError(f"the datasets must name one box footprint in their cards (found {found})")
    data = PushData(
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.y for p in parts]),
        tuple(i for p in parts for i in p.sample_ids),
    )
    dropped = 0
    if filtered:
        keep = moved(data, cfg.filter_min_movement_m, cfg.rotation_weight_m_per_rad)
        dropped = int((~keep).sum())
        data = data.subset(np.flatnonzero(keep))
    digest = hashlib.sha256((("filtered:" if filtered else "all:") + ",".join(hashes)).encode()).hexdigest()
    ref = ma.DataRef(datasets=tuple(names), sha256=digest, rows=len(data))
    ((length, width),) = footprints
    return TrainingData(
        split(data, cfg.test_ratio, cfg.validation_ratio, cfg.seed), ref, Footprint(length, width), filtered, dropped
    )
