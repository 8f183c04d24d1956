"""Yu et al. 2016's repeat protocol (section VII) on the simulated cell: one push, many times from one start, with
the process noise on; its spread as a share of the mean motion, beside the paper's Table IV row for the table's
material. Used by `pushlab bench fidelity`."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.sim.box_pushes import PushOutcome, SidePush
from services.sim.table_materials import (
    PAPER_OFFSET_SHARE,
    PAPER_TRAVEL_M,
    TABLE_MATERIALS,
    RepeatSpread,
)

#: where the box starts: far enough from the arm's base for 15 cm of travel inside the table and the arm's reach
PAPER_START = SE2Pose.of(0.0, -0.05, 0.0)


def paper_push(cell: CellConfig) -> SidePush:
    """The paper's push on the cell's box: on the long side, halfway between its middle and its end, along the
    normal, 15 cm of pusher travel after first contact."""
    return SidePush(PAPER_OFFSET_SHARE * cell.box.length_m, 0.0, PAPER_TRAVEL_M)


@dataclass
class PaperSpread:
    """The outcomes of the repeats and their spread as Table IV states it."""

    material: str
    outcomes: list[PushOutcome]
    friction_factor_after: float = 1.0  # the table's wear factor when the repeats were done

    def _translations(self) -> np.ndarray:
        return np.array([o.translation_m for o in self.outcomes])

    def mean_translation_m(self) -> float:
        return float(np.linalg.norm(self._translations().mean(axis=0)))

    def translation_std_m(self) -> float:
        return float(np.sqrt(np.sum(np.var(self._translations(), axis=0))))

    def mean_rotation_rad(self) -> float:
        return float(np.mean([o.rotation_rad for o in self.outcomes]))

    def rotation_std_rad(self) -> float:
        return float(np.std([o.rotation_rad for o in self.outcomes]))

    def translation_std_percent(self) -> float:
        return 100.0 * self.translation_std_m() / max(self.mean_translation_m(), 1e-9)

    def rotation_std_percent(self) -> float:
        return 100.0 * self.rotation_std_rad() / max(abs(self.mean_rotation_rad()), 1e-9)

    @property
    def paper(self) -> RepeatSpread:
        return TABLE_MATERIALS[self.material].repeats

    def ratios(self) -> tuple[float, float]:
        """(translation, rotation) spread as a multiple of the paper's, each as % of the mean motion."""
        return (
            self.translation_std_percent() / self.paper.translation_std_percent,
            self.rotation_std_percent() / self.paper.rotation_std_percent,
        )

    def within(self, band_ratio: float) -> bool:
        """Both spreads within 1/band_ratio to band_ratio times the paper's."""
        return all(1.0 / band_ratio <= r <= band_ratio for r in self.ratios() if math.isfinite(r))


def run_paper_repeats(
    push: Callable[[SidePush, SE2Pose], PushOutcome], cell: CellConfig, material: str, repeats: int,
    advance: Callable[[], None],
) -> PaperSpread:  # fmt: skip
    """`repeats` of the paper's push from PAPER_START; `push` puts the box there and pushes it (at the paper's
    20 mm/s: PAPER_PUSH_SPEED_M_S)."""
    if repeats < 2:
        raise ValueError(f"a spread needs 2 or more repeats, got {repeats}")
    if material not in TABLE_MATERIALS:
        raise ValueError(f"table material {material!r} is not one of {sorted(TABLE_MATERIALS)}")
    side = paper_push(cell)
    outcomes = []
    for _ in range(repeats):
        outcomes.append(push(side, PAPER_START))
        advance()
    return PaperSpread(material, outcomes)
