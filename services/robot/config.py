"""The `[services.robot]` block: which arm to drive and how pushes become arm motion (thesis 4.1.1). The cell's
geometry (base pose, pusher, table) is the lab_config's `[cell]` block."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, field_validator, model_validator

from lab_config.blocks import check_host
from lab_config.service_block import ServiceConfig
from protocols.push_geometry import ROBOT_SETBACK_M, ROBOT_TABLE_MARGIN_M

if TYPE_CHECKING:
    from lab_config.cell import CellConfig

#: the pusher tip clears what it passes over by at least this much (transit over the box and obstacles)
CLEARANCE_M = 0.01


class RobotConfig(ServiceConfig):
    arm_host: str = Field(default="127.0.0.2", description="the UR controller's address (a sim or a real UR5)")
    rtde_frequency_hz: float = Field(
        default=-1.0, ge=-1, le=500, description="-1: ur_rtde picks 125 Hz (CB3) / 500 Hz (e-Series maximum)"
    )
    arm_state_rate_hz: float = Field(default=10.0, gt=0, le=500, description="arm_state publish rate")
    table_margin_m: float = Field(
        default=ROBOT_TABLE_MARGIN_M, ge=0, le=0.2, description="keep the pusher this far inside the edge"
    )
    setback_m: float = Field(
        default=ROBOT_SETBACK_M,
        gt=0,
        le=0.2,
        description="Start lies this far before the approach point: the push speed is reached within 0.2 mm at "
        "accel_m_s2, and 1.5 cm covers localisation and pusher errors of a few mm",
    )
    push_height_m: float = Field(default=0.025, gt=0, le=0.2, description="pusher tip centre above the table")
    retreat_height_m: float = Field(
        default=0.25, gt=0, le=1.0, description="above Start: clear camera view (4.1.1); UR5 reach 0.85 m"
    )
    transit_height_m: float = Field(default=0.22, gt=0, le=1.0, description="above the box (11.2 cm) and obstacles")
    push_speed_m_s: float = Field(default=0.02, gt=0, le=0.1, description="quasi-static: 1-3 cm/s")
    transit_speed_m_s: float = Field(
        default=0.5, gt=0, le=1.0, description="UR5 datasheet: TCP up to 1 m/s; half of it over the table"
    )
    accel_m_s2: float = Field(
        default=2.0, gt=0, le=5.0, description="URScript's movel default is 1.2; transits of 0.2 m are accel-bound"
    )
    occluder_radius_m: float = Field(
        default=0.05, gt=0, le=0.5, description="arm above the tip as the camera sees it: UR5 wrist 75 mm + 1 cm"
    )
    occluder_height_m: float = Field(
        default=0.45, gt=0, le=2.0, description="tip to above the wrist: 0.2 m pusher + UR5 wrists 0.1 + 0.1 m + margin"
    )
    view_clear_radii_m: tuple[float, ...] = Field(
        default=(0.22, 0.3), min_length=1, max_length=8, description="where to look for a view-clear rest point"
    )
    park_point_m: tuple[float, float, float] = Field(
        default=(0.0, 0.27, 0.3), description="table frame: beside the base, behind the table as the camera sees it"
    )
    motion_timeout_s: float = Field(default=60.0, gt=0, le=600, description="longest one motion may take")
    protective_stop_unlock_delay_s: float = Field(
        default=5.0, ge=0, le=60, description="UR: a protective stop can be released 5 s after it happened"
    )
    reconnect_period_s: float = Field(
        default=0.5, gt=0, le=60, description="retry period while the arm is unreachable (back within 3 s)"
    )
    arm_call_timeout_s: float = Field(
        default=1.0, gt=0, le=30, description="deadline of one ur_rtde call: 2-16 ms each (RTDE facts 7.12)"
    )
    # UR's RTDE watchdog (URScript rtde_set_watchdog, ur_rtde setWatchdog), armed with each control script: the
    # controller stops the arm and the program when this service or its ur_rtde worker falls silent for a period.
    arm_watchdog_min_frequency_hz: float = Field(
        default=2.0,
        ge=0,
        le=125,
        description="0: not armed; 2 Hz: the arm stops 0.5 s after the robot hangs or dies. UR's example takes 10 Hz "
        "on a dedicated PC; on a 2-core host running three test labs the robot's kicks fell silent for up to 0.46 s",
    )
    arm_watchdog_kick_hz: float = Field(
        default=25.0, gt=0, le=500, description="how often an idle robot feeds it: 12 kicks per 2 Hz period"
    )
    process_nice: int = Field(
        default=-10,
        ge=-20,
        le=19,
        description="above other work (the ur_rtde worker and the watchdog's feeder inherit it): a starved kick "
        "stops the arm, as ur_rtde's rt_priority advises for a control loop; needs root or CAP_SYS_NICE",
    )
    arm_connect_timeout_s: float = Field(
        default=8.0, gt=0, le=120, description="connect + script upload: ur_rtde waits up to 5 s for the script"
    )

    @field_validator("arm_host")
    @classmethod
    def _host(cls, value: str) -> str:
        return check_host(value)

    @field_validator("rtde_frequency_hz")
    @classmethod
    def _frequency(cls, value: float) -> float:
        if value != -1 and value <= 0:
            raise ValueError("must be -1 (the client's default) or a rate above 0 Hz")
        return value

    @model_validator(mode="after")
    def _kicks_faster_than_the_watchdog(self) -> RobotConfig:
        armed_hz, kick_hz = self.arm_watchdog_min_frequency_hz, self.arm_watchdog_kick_hz
        if armed_hz > 0 and kick_hz < 3 * armed_hz:
            raise ValueError(
                f"arm_watchdog_kick_hz ({kick_hz:g}) must be at least 3x arm_watchdog_min_frequency_hz "
                f"({armed_hz:g}): one late kick would stop the arm"
            )
        return self

    @model_validator(mode="after")
    def _heights_in_order(self) -> RobotConfig:
        if not self.push_height_m < self.transit_height_m <= self.retreat_height_m:
            raise ValueError(
                f"heights must go push_height_m ({self.push_height_m:g}) < transit_height_m "
                f"({self.transit_height_m:g}) <= retreat_height_m ({self.retreat_height_m:g})"
            )
        return self

    def problems_with_cell(self, cell: CellConfig) -> list[tuple[str, str]]:
        """(field, problem) where this block does not fit the cell it drives."""
        r, box = cell.robot, cell.box
        tallest = max([box.height_m, *(o.height_m for o in cell.obstacles)])
        problems = []
        if self.push_height_m < r.pusher_radius_m + 0.001:
            problems.append(
                ("push_height_m", f"{self.push_height_m:g} m puts the pusher tip (radius {r.pusher_radius_m:g} m) "
                 "into the table")
            )  # fmt: skip
        if self.push_height_m >= box.height_m:
            problems.append(("push_height_m", f"{self.push_height_m:g} m passes over the {box.height_m:g} m box"))
        if self.transit_height_m - r.pusher_radius_m < tallest + CLEARANCE_M:
            problems.append(
                ("transit_height_m", f"{self.transit_height_m:g} m does not clear the tallest thing on the table "
                 f"({tallest:g} m) by {CLEARANCE_M:g} m")
            )  # fmt: skip
        return problems


CONFIG_MODEL = RobotConfig
