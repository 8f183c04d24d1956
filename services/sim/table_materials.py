"""The table surfaces of Yu, Bauza, Fazeli & Rodriguez 2016 ("More than a Million Ways to Be Pushed", IROS 2016):
their measured friction over the surface and its wear, and the spread of 2,000 repeats of one push (Table IV).
Pure data; figures as read in `pushing-noise-facts.md`. Yu's object was a steel block on the surface; the cell's
box is cardboard, so the sim takes the relative figures (variation over the surface, wear, spread of repeats), not
the absolute friction coefficients (`[services.sim.contact].table_friction_ratio` stays the cell's)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

MaterialName = Literal["abs", "delrin", "plywood", "pu"]


@dataclass(frozen=True)
class RepeatSpread:
    """Yu 2016 Table IV: the spread of the final pose over repeats of one push, as a share of the mean motion."""

    mean_mm_mm_deg: tuple[float, float, float]  # (dx mm, dy mm, dtheta deg)
    translation_std_mm: float
    translation_std_percent: float
    rotation_std_deg: float
    rotation_std_percent: float


@dataclass(frozen=True)
class TableMaterial:
    name: MaterialName
    friction_mean: float  # section V-2: dynamic friction before the 100 scans (steel on the surface)
    friction_std_over_surface: float  # section V-1, Fig. 3: std of the friction map over about 20 x 40 cm
    friction_after_wear: float  # section V-2, Fig. 4: after 100 scans of the surface
    repeats: RepeatSpread  # section VII, Table IV

    @property
    def surface_std_ratio(self) -> float:
        """The friction's coefficient of variation over the surface."""
        return self.friction_std_over_surface / self.friction_mean

    @property
    def wear_ratio(self) -> float:
        """The share of friction lost over the 100 scans."""
        return 1.0 - self.friction_after_wear / self.friction_mean


TABLE_MATERIALS: dict[str, TableMaterial] = {
    "abs": TableMaterial("abs", 0.15, 0.017, 0.13, RepeatSpread((40.1, -67.6, 74.7), 5.5, 7.1, 3.2, 4.3)),
    "delrin": TableMaterial("delrin", 0.16, 0.016, 0.12, RepeatSpread((38.8, -50.7, 78.5), 3.4, 5.2, 1.3, 1.6)),
    "plywood": TableMaterial("plywood", 0.28, 0.024, 0.24, RepeatSpread((36.4, -93.6, 70.2), 8.1, 8.0, 4.2, 6.0)),
    "pu": TableMaterial("pu", 0.29, 0.064, 0.28, RepeatSpread((40.2, -85.0, 69.3), 11.7, 12.5, 4.5, 6.5)),
}

#: Yu 2016 section VII: the repeated push; contact halfway between the centre and the edge of the side, along its
#: normal, at 20 mm/s, for 15 cm of pusher travel
PAPER_PUSH_SPEED_M_S = 0.02
PAPER_TRAVEL_M = 0.15
PAPER_OFFSET_SHARE = 0.25  # of the side's length from its middle: halfway between centre and edge
