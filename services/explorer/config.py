"""The `[services.explorer]` block: where the dataset goes, which exploration protocol (thesis table 3.1), how
many pushes this robot makes, and how hard it tries when a localisation or a push fails. The zones (thesis
3.2.3) and the box are the lab_config's `[cell]` block."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, field_validator

from lab_config.service_block import ServiceConfig
from protocols.push_dataset import WRITER_NAME
from protocols.push_geometry import PROTOCOLS

if TYPE_CHECKING:
    from lab_config.cell import CellConfig


class ExplorerConfig(ServiceConfig):
    dataset_dir: str = Field(
        default="datasets/recorded/explore", min_length=1, description="dataset folder (its name names the dataset)"
    )
    robot_id: str = Field(default="r0", description="this robot of a farm: names its parts and sample ids")
    protocol: int = Field(default=2, ge=1, le=4, description="thesis table 3.1")
    pushes_count: int = Field(
        default=100, ge=0, le=10_000_000, description="samples this robot adds to the dataset (resumed after restarts)"
    )
    seed: int = Field(default=1, ge=0, description="push draws; a restart continues with seed + samples so far")
    part_size_count: int = Field(default=50, ge=1, le=100_000, description="samples per Parquet part")
    snapshots: bool = Field(default=True, description="three frames per push (thesis 4.1.2): before, contact, after")
    localize_timeout_s: float = Field(
        default=5.0, gt=0, le=120, description="a settled pose needs 3 agreeing frames: ~0.1 s in the sim"
    )
    localize_retries_count: int = Field(
        default=3, ge=0, le=100, description="after a failed localisation: park the arm clear and try again"
    )
    push_timeout_s: float = Field(default=120.0, gt=0, le=600, description="longest one push request may take")
    max_rejections_count: int = Field(
        default=10_000, ge=1, description="draws per push in the safety zone before giving up (about 1 in 9 passes)"
    )
    recover_period_s: float = Field(default=1.0, gt=0, le=60, description="wait before retrying a lost service")
    strategy: Literal["random", "coverage", "uncertainty"] = Field(
        default="coverage",
        description="random: thesis table 3.1, each push as drawn; coverage: of candidates_count draws, the one "
        "that leaves the box where starts are scarcest (`coverage.py`, `push_choice.py`); uncertainty: the same "
        "with the learner's predicted spread of each draw weighing for it (coverage when no model answers)",
    )
    uncertainty_weight: float = Field(
        default=1.0, ge=0, le=100, description="a draw's spread over the draws' mean spread, against scarcity"
    )
    stop_when_learned: bool = Field(
        default=False, description="end the exploration when the learner's stopping rule holds (thesis 6)"
    )
    predict_timeout_s: float = Field(
        default=0.5, gt=0, le=10, description="the learner's deadline: later, the push is chosen by coverage"
    )
    candidates_count: int = Field(default=16, ge=2, le=256, description="draws the coverage strategy chooses among")
    uncertainty_candidates_count: int = Field(
        default=4,
        ge=2,
        le=256,
        description="draws the uncertainty strategy chooses among: fewer keep its pushes nearer the protocol's "
        "distribution (bench active, 300 pushes x 3 seeds, held-out random pushes: 4 draws 7.11 mm, random 7.29; "
        "16 draws 8.20 mm against random 7.19 over 2 seeds)",
    )
    coverage_cell_m: float = Field(
        default=0.05, gt=0, le=0.5, description="grid pitch coverage is counted on (issue 26: 5 cm cells)"
    )
    coverage_yaw_bin_deg: float = Field(
        default=30.0, gt=0, le=180, description="yaw histogram bins, over the box's symmetry (issue 26: 30 deg)"
    )
    choice_temperature: float = Field(
        default=0.02,
        ge=0,
        le=100,
        description="0: always the scarcest candidate; larger: closer to random (a cell pitch of way weighs 0.3)",
    )

    @field_validator("robot_id")
    @classmethod
    def _robot(cls, value: str) -> str:
        if not WRITER_NAME.match(value):
            raise ValueError(f"{value!r}: lower-case letters, digits and _ only (it names files)")
        return value

    @field_validator("coverage_yaw_bin_deg")
    @classmethod
    def _bins(cls, value: float) -> float:
        if not (180.0 / value).is_integer():
            raise ValueError(f"{value} deg does not divide 180 deg into whole bins")
        return value

    def problems_with_cell(self, cell: CellConfig) -> list[tuple[str, str]]:
        wanted = PROTOCOLS[self.protocol].object_variant
        if cell.box.variant != wanted:
            return [("protocol", f"protocol {self.protocol} pushes object {wanted}; [cell.box] is {cell.box.variant}")]
        return []


CONFIG_MODEL = ExplorerConfig
