"""Push datasets into training data: read (protocols.push_dataset), features, the optional failed-attempts filter,
the seeded split, and the data reference an artifact records (which datasets, their content hash, rows)."""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.push_geometry import Footprint
from services.learner.config import LearnerConfig
from services.learner.features import FeatureError, PushData, Split, moved, push_data, split, split_by_id


@dataclass(frozen=True)
class TrainingData:
    """`split.test` is the same pushes whether `filtered` or not: the filter drops failed attempts from the
    training and validation sets only."""

    split: Split
    ref: ma.DataRef
    footprint: Footprint
    filtered: bool
    dropped_count: int  # by the filter, from training and validation

    @property
    def takes_pose(self) -> bool:
        return self.split.train.takes_pose

    def with_pose(self) -> TrainingData:
        """The same split and pushes with the box's pose at the start as inputs too."""
        return dataclasses.replace(self, split=self.split.with_pose())

    def split_signature(self, cfg: LearnerConfig) -> dict[str, object]:
        """What makes two trainings comparable: the data (its hash, the filter) and the split (seed, ratios,
        sizes). A search study records it; a report refuses a study whose signature differs."""
        s = self.split
        return {
            "data_sha256": self.ref.sha256,
            "filtered": self.filtered,
            "split_seed": cfg.seed,
            "test_ratio": cfg.test_ratio,
            "validation_ratio": cfg.validation_ratio,
            "sizes": [len(s.train), len(s.validation), len(s.test)],
        }


def load_training_data(
    datasets: list[Path], cfg: LearnerConfig, filtered: bool, stable_split: bool = False
) -> TrainingData:
    """`stable_split`: each push's part by its id (`split_by_id`), for a dataset that grows (online learning)."""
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
        np.concatenate([p.start for p in parts if p.start is not None]),
    )
    # the split first, over every push: the test set is the same pushes filtered or not (figure 5.7's two
    # columns compare like with like); the filter then drops failed attempts from training and validation only
    parts_split = (split_by_id if stable_split else split)(data, cfg.test_ratio, cfg.validation_ratio, cfg.seed)
    dropped = 0
    if filtered:
        w = cfg.rotation_weight_m_per_rad
        kept = []
        for part in (parts_split.train, parts_split.validation):
            keep = moved(part, cfg.filter_min_movement_m, w)
            dropped += int((~keep).sum())
            kept.append(part.subset(np.flatnonzero(keep)))
        if len(kept[0]) < 2 or len(kept[1]) < 1:
            raise FeatureError(f"the filter leaves {len(kept[0])} training and {len(kept[1])} validation pushes")
        parts_split = Split(kept[0], kept[1], parts_split.test)
    digest = hashlib.sha256((("filtered:" if filtered else "all:") + ",".join(hashes)).encode()).hexdigest()
    used = len(parts_split.train) + len(parts_split.validation) + len(parts_split.test)
    ref = ma.DataRef(datasets=tuple(names), sha256=digest, rows=used)
    ((length, width),) = footprints
    return TrainingData(parts_split, ref, Footprint(length, width), filtered, dropped)
