"""The `[services.planner]` block: which model, strategy, OMPL planner and executor, the planner configuration
of thesis table 3.3, and the benchmark scenarios. Obstacles and the table are the lab_config's `[cell]` block
(a request may bring its own obstacles)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from lab_config.blocks import ConfigBlock
from lab_config.cell import ObstacleConfig
from lab_config.service_block import ServiceConfig
from protocols.messages.plan import ExecutorName, PlannerName, PlanningStrategy


class PlanScenario(ConfigBlock):
    """A `pushlab bench plan` scenario: the box from `start` to `goal` (table frame x, y, yaw) with these obstacles
    on the table (they replace the cell's for the run)."""

    name: str = Field(min_length=1, max_length=40, pattern=r"^[a-z0-9_]+$")
    #: what the scenario asks of the planner (the report groups by it); any scenario with obstacles counts in the
    #: bench's goal
    kind: Literal[
        "translation", "rotation", "obstacle", "gap", "narrow_gap", "turn_in_place", "edge", "park", "u_turn", "slalom"
    ]
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    obstacles: tuple[ObstacleConfig, ...] = Field(default=(), max_length=16)

    @property
    def has_obstacles(self) -> bool:
        return bool(self.obstacles)


class PlannerConfig(ServiceConfig):
    model_dir: str = Field(
        default="", description="model artifact folder; empty: the newest artifact in the learner's models_dir"
    )
    strategy: PlanningStrategy = Field(default="chained", description="thesis 3.4.2; chained did best in 5.4")
    planner: PlannerName = Field(default="RRT", description="control RRT (thesis); KPIECE1 and SST to compare")
    executor: ExecutorName = Field(default="multi_step", description="thesis 3.5: greedy, mpc, multi_step")
    goal_threshold_m: float = Field(default=0.05, gt=0, le=1, description="SE(2) distance, thesis table 3.3")
    goal_margin_m: float = Field(
        default=0.005,
        ge=0,
        le=0.5,
        description="plans and executors aim this much inside the goal threshold: the camera's error (bench "
        "localize: p95 3 mm, yaw 0.01 rad) would otherwise leave a box measured at the threshold truly outside it",
    )
    rotation_weight_m_per_rad: float = Field(default=0.5, gt=0, le=10, description="SE(2) distance, thesis 3.3.2")
    goal_bias_ratio: float = Field(default=0.1, ge=0, le=1, description="table 3.3: 0.05, 0.1, 0.25, 0.5, 0.75")
    max_control_duration_count: int = Field(
        default=5, ge=1, le=100, description="pushes one tree edge may repeat; table 3.3: 1, 5, 10, 25, 50, 100"
    )
    intermediate_states: bool = Field(default=False, description="table 3.3: a tree node after every push")
    samples_count: int = Field(default=100, ge=1, le=10_000, description="k of algorithms 3.1-3.3")
    chain_spread_ratio: float = Field(
        default=0.05, gt=0, le=0.5, description="chained: approach drawn N(previous, spread) on the [0, 1) border"
    )
    chain_fallback: bool = Field(
        default=True,
        description="chained: when no push near the previous approach gets closer, draw the k candidates anywhere "
        "on the border (thesis 3.4.2 lets chains jump sides at corners; this lets a stuck chain jump anywhere)",
    )
    steer_extend: bool = Field(
        default=True,
        description="steered: when no repeated push reaches the sampled state (algorithm 3.3's success), extend "
        "the tree with the one that got closest instead of adding nothing",
    )
    push_distance_range_m: tuple[float, float] = Field(default=(0.01, 0.03), description="thesis 3.4.1: 1-3 cm")
    push_angle_limit_rad: float = Field(default=0.5, gt=0, le=0.5, description="thesis 3.4.1: -0.5..0.5 rad")
    clearance_m: float = Field(default=0.015, ge=0, le=0.2, description="box footprint to obstacles, planned")
    spread_aware: bool = Field(
        default=True,
        description="chance constraint (issue 26): with a model that has uncertainty, each push must leave the box "
        "clear by the clearance plus its predicted spread's quantile at spread_confidence_ratio (services/planner/"
        "spread_margins.py); off: the clearance alone, as the thesis plans",
    )
    spread_confidence_ratio: float = Field(
        default=0.99, ge=0.5, lt=1.0, description="one-sided probability that a push's outcome keeps the clearance"
    )
    spread_fallback_confidence_ratio: float = Field(
        default=0.95,
        ge=0.0,
        lt=1.0,
        description="an executor that finds no plan keeping the clearance at spread_confidence_ratio plans at this "
        "lower one instead (counted, said in its progress); 0: none, the execution stops there",
    )
    spread_preference_weight: float = Field(
        default=1.0,
        ge=0,
        le=100,
        description="directed and chained choices: a candidate's distance to the target counts its 1-sigma spread "
        "times this (metres per metre): of pushes making equal progress, the one the model is surer of",
    )
    arm_reach_m: float = Field(
        default=0.78,
        gt=0,
        le=5,
        description="pusher points at most this far from the base axis: a UR5 pointing down reaches 0.79 m at the "
        "0.25 m retreat height above Start here (services.sim.ur_kinematics, measured)",
    )
    table_margin_m: float = Field(
        default=0.05,
        ge=0,
        le=0.2,
        description="box footprint this far inside the table edge: room for the pusher to push it back (setback "
        "1.5 cm + tip radius 0.8 cm + the robot's 2 cm margin); a box at the edge can only be slid along it",
    )
    plan_time_limit_s: float = Field(default=3.0, gt=0, le=600, description="one OMPL solve; it stops when exact")
    plan_attempts_count: int = Field(default=3, ge=1, le=100, description="solves before a step gives up")
    deviation_threshold_m: float = Field(
        default=0.05, gt=0, le=1, description="multi-step MPC: replan beyond this SE(2) distance (thesis 3.6)"
    )
    reuse_plans: bool = Field(
        default=True,
        description="keep the rest of the last plan while the model, rolled from the pose now, "
        "still takes it to the goal: consecutive plans agree (thesis 6)",
    )
    reuse_tolerance_m: float = Field(default=0.1, gt=0, le=1, description="kept plan must end this near the goal")
    max_pushes_count: int = Field(
        default=150,
        ge=1,
        le=10_000,
        description="one execution gives up after these (a first RRT plan round an obstacle: 40-90)",
    )
    push_timeout_s: float = Field(default=120.0, gt=0, le=600, description="longest one push request may take")
    localize_timeout_s: float = Field(default=5.0, gt=0, le=120)
    seed: int = Field(default=1, ge=0)
    scenarios: tuple[PlanScenario, ...] = Field(default=(), max_length=64, description="`pushlab bench plan`")

    @property
    def stop_threshold_m(self) -> float:
        """The SE(2) distance plans are solved to and executions stop at: the goal threshold less the margin."""
        return self.goal_threshold_m - self.goal_margin_m

    @model_validator(mode="after")
    def _ranges(self) -> PlannerConfig:
        lo, hi = self.push_distance_range_m
        if not 0 < lo <= hi <= 0.2:
            raise ValueError(f"push_distance_range_m must be 0 < min <= max <= 0.2, got ({lo}, {hi})")
        if self.stop_threshold_m <= 0:
            margin, threshold = self.goal_margin_m, self.goal_threshold_m
            raise ValueError(f"goal_margin_m ({margin:g}) must be smaller than goal_threshold_m ({threshold:g})")
        fallback, confidence = self.spread_fallback_confidence_ratio, self.spread_confidence_ratio
        if fallback and not 0.5 <= fallback < confidence:
            raise ValueError(f"spread_fallback_confidence_ratio ({fallback:g}) must be 0 (none) or in "
                             f"[0.5, spread_confidence_ratio ({confidence:g}))")  # fmt: skip
        names = [s.name for s in self.scenarios]
        if len(set(names)) != len(names):
            raise ValueError(f"scenario names must be unique: {names}")
        return self


CONFIG_MODEL = PlannerConfig
