"""The `[cell]` block: the physical cell every service works in, described once (table, robot mount and pusher,
box variants, tags, camera mounting, obstacles, the safety zones of thesis 3.2.3). The sim builds its world from
it, the robot its kinematics, the camera its tag layout, the explorer and planner their zones and obstacles;
no service keeps its own copy of a cell number.

Frames: the table frame has its origin at the centre of the table top, z up (DESIGN.md). Units in field names;
each number says where it comes from (thesis section, datasheet, or "assumption" where nothing was given).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from lab_config.blocks import ConfigBlock
from protocols.push_geometry import Footprint
from protocols.se2 import SE2Pose, wrap_angle

Zone = Literal["inner", "safety", "emergency"]


class _Block(ConfigBlock):
    pass


class TableConfig(_Block):
    """The table top (assumption: the thesis gives no size; large enough for the zones and the robot's reach)."""

    length_m: float = Field(default=0.9, gt=0, le=5, description="along table x")
    width_m: float = Field(default=0.7, gt=0, le=5, description="along table y")
    height_m: float = Field(default=0.75, gt=0, le=2, description="floor to table top")


class RobotMountConfig(_Block):
    """The arm, where its base stands, and the pusher stick on its flange (thesis 4.1)."""

    model: Literal["ur5", "ur5e"] = Field(default="ur5", description="thesis 4: a UR5 (CB3); or a UR5e")
    base_x_m: float = Field(default=0.0, ge=-3, le=3, description="base origin in the table frame: behind +y")
    base_y_m: float = Field(default=0.48, ge=-3, le=3)
    base_yaw_rad: float = Field(default=0.0, ge=-math.pi, le=math.pi, description="base x axis vs table x")
    mount_plate_size_m: float = Field(
        default=0.42, gt=0, le=1.5, description="square plate under the base (tag bundle)"
    )
    mount_plate_thickness_m: float = Field(default=0.004, gt=0, le=0.1, description="the base stands on it")
    pusher_length_m: float = Field(
        default=0.2, gt=0, le=0.6, description="flange to the tip of the pusher stick: its holder clears the box"
    )
    pusher_radius_m: float = Field(default=0.008, gt=0, le=0.05, description="rounded stick tip (thesis 4.1)")
    home_joint_positions_rad: tuple[float, float, float, float, float, float] = (
        math.pi / 2,
        -1.9,
        1.9,
        -1.57,
        -1.5708,
        0.0,
    )
    joint_limit_rad: float = Field(default=2 * math.pi, gt=0, le=2 * math.pi, description="UR5 datasheet: +-360 deg")

    @model_validator(mode="after")
    def _home_within_limits(self) -> RobotMountConfig:
        if any(abs(q) > self.joint_limit_rad for q in self.home_joint_positions_rad):
            raise ValueError(
                f"home_joint_positions_rad must be within +-joint_limit_rad ({self.joint_limit_rad:g} rad), "
                f"got {self.home_joint_positions_rad}"
            )
        return self

    @property
    def base_pose(self) -> SE2Pose:
        """The robot base frame's SE(2) pose in the table frame (its z axis is the table's)."""
        return SE2Pose.of(self.base_x_m, self.base_y_m, self.base_yaw_rad)

    @property
    def base_height_m(self) -> float:
        """Base origin above the table top: it stands on the mount plate."""
        return self.mount_plate_thickness_m

    @property
    def tcp_offset(self) -> tuple[float, float, float, float, float, float]:
        """The pusher tip's TCP in the flange frame: the centre of the rounded tip."""
        return (0.0, 0.0, self.pusher_length_m - self.pusher_radius_m, 0.0, 0.0, 0.0)


class BoxInsert(_Block):
    """A weight inside the box (variants B and C), standing in one corner, `wall_gap_m` from the walls."""

    corner_x: Literal[-1, 1]
    corner_y: Literal[-1, 1]
    size_m: tuple[float, float, float]
    mass_kg: float = Field(gt=0, le=20)
    wall_gap_m: float = Field(default=0.003, ge=0, le=0.05)

    @field_validator("size_m")
    @classmethod
    def _positive(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(0 < v <= 1 for v in value):
            raise ValueError(f"each size must be in (0, 1] m, got {value}")
        return value


class BoxConfig(_Block):
    """The pushed object: the thesis's cardboard box (thesis 3.2.2: 23 x 16.2 x 11.2 cm) and its variants. The
    shell mass and the B and C weights are assumptions: the thesis shows them (figure 3.2) but gives no masses;
    they are sized so the weights shift the support pressure strongly, as the thesis intends."""

    variant: Literal["A", "B", "C"] = Field(default="A", description="A empty, B wood block, C two plates")
    length_m: float = Field(default=0.23, gt=0, le=1)
    width_m: float = Field(default=0.162, gt=0, le=1)
    height_m: float = Field(default=0.112, gt=0, le=1)
    shell_mass_kg: float = Field(default=0.25, gt=0, le=20, description="the empty cardboard box; assumption")
    inserts_b: tuple[BoxInsert, ...] = (BoxInsert(corner_x=1, corner_y=1, size_m=(0.09, 0.07, 0.06), mass_kg=0.3),)
    inserts_c: tuple[BoxInsert, ...] = (
        BoxInsert(corner_x=1, corner_y=1, size_m=(0.07, 0.07, 0.01), mass_kg=0.4),
        BoxInsert(corner_x=1, corner_y=-1, size_m=(0.07, 0.07, 0.01), mass_kg=0.4),
    )
    start_x_m: float = Field(
        default=0.0, ge=-2.5, le=2.5, description="where the box is put at the start and after a reset"
    )
    start_y_m: float = Field(default=0.0, ge=-2.5, le=2.5)
    start_yaw_rad: float = Field(default=0.0, ge=-math.pi, le=math.pi)

    @model_validator(mode="after")
    def _inserts_fit(self) -> BoxConfig:
        for name, inserts in (("inserts_b", self.inserts_b), ("inserts_c", self.inserts_c)):
            for insert in inserts:
                sx, sy, sz = insert.size_m
                gap = 2 * insert.wall_gap_m
                if sx + gap > self.length_m or sy + gap > self.width_m or sz + gap > self.height_m:
                    raise ValueError(f"{name}: an insert of {insert.size_m} m does not fit the box")
        return self

    @property
    def start_pose(self) -> SE2Pose:
        return SE2Pose.of(self.start_x_m, self.start_y_m, self.start_yaw_rad)

    @property
    def footprint(self) -> Footprint:
        return Footprint(self.length_m, self.width_m)

    @property
    def yaw_period_rad(self) -> float:
        """The turn after which the box is the same box again: half a turn for the empty rectangle (A), a whole
        one when an insert makes its ends differ (B, C; the tag on top is a marking, not a difference)."""
        return math.pi if not self.inserts() else 2 * math.pi

    def inserts(self) -> tuple[BoxInsert, ...]:
        return {"A": (), "B": self.inserts_b, "C": self.inserts_c}[self.variant]

    def insert_centre_m(self, insert: BoxInsert) -> tuple[float, float, float]:
        """Where an insert's centre is in the box frame (origin at the box centre), resting on the bottom."""
        sx, sy, sz = (s / 2 for s in insert.size_m)
        hl, hw, hh = self.length_m / 2, self.width_m / 2, self.height_m / 2
        gap = insert.wall_gap_m
        return (insert.corner_x * (hl - sx - gap), insert.corner_y * (hw - sy - gap), -hh + sz + gap)

    def mass_and_com(self) -> tuple[float, tuple[float, float]]:
        """Total mass (kg) and centre of mass in the footprint (box frame): the shell centred, plus the inserts."""
        inserts = self.inserts()
        mass = self.shell_mass_kg + sum(i.mass_kg for i in inserts)
        com = [sum(i.mass_kg * self.insert_centre_m(i)[k] for i in inserts) / mass for k in (0, 1)]
        return mass, (com[0], com[1])


#: AprilTag 36h11: the black square spans 8 cells (6x6 code + a black border); printed with one white cell round
TAG_BLACK_CELLS = 8
TAG_WHITE_CELLS = 1


class TagLayoutConfig(_Block):
    """AprilTags 36h11 (thesis 4.2): one on the box top, centred; a bundle of four on the mount plate corners."""

    box_tag_id: int = Field(default=0, ge=0, le=586)
    box_tag_size_m: float = Field(default=0.08, gt=0, le=0.5, description="black square edge")
    bundle_tag_ids: tuple[int, int, int, int] = (1, 2, 3, 4)
    bundle_tag_size_m: float = Field(default=0.09, gt=0, le=0.5, description="black square edge")
    bundle_edge_margin_m: float = Field(default=0.005, ge=0, le=0.2, description="printed tag edge to the plate edge")
    tag_thickness_m: float = Field(default=0.0008, gt=0, le=0.01, description="printed tag on the surface")

    @model_validator(mode="after")
    def _distinct_ids(self) -> TagLayoutConfig:
        ids = (self.box_tag_id, *self.bundle_tag_ids)
        if len(set(ids)) != len(ids) or not all(0 <= i <= 586 for i in ids):
            raise ValueError(
                f"tag ids must be distinct 36h11 ids (0-586): box {self.box_tag_id}, bundle {list(self.bundle_tag_ids)}"
            )
        return self

    @staticmethod
    def printed_size_m(black_size_m: float) -> float:
        """Edge of the printed square including its white margin."""
        return black_size_m * (TAG_BLACK_CELLS + 2 * TAG_WHITE_CELLS) / TAG_BLACK_CELLS


class CameraMountConfig(_Block):
    """Where the camera is meant to be mounted (thesis 4: a Kinect2 in front of the table facing table and robot
    mount); its true pose differs by the mounting error, found from the tag bundle."""

    position_m: tuple[float, float, float] = (0.0, -0.95, 0.8)
    look_at_m: tuple[float, float, float] = (0.0, 0.12, 0.0)

    @model_validator(mode="after")
    def _a_real_view(self) -> CameraMountConfig:
        if any(abs(v) > 10 for v in (*self.position_m, *self.look_at_m)):
            raise ValueError("the camera and what it looks at are within 10 m of the table centre")
        d = [a - b for a, b in zip(self.look_at_m, self.position_m, strict=True)]
        if math.hypot(*d) < 0.05 or math.hypot(d[0], d[1]) < 1e-6:
            raise ValueError("the camera must look at a point at least 5 cm away and not straight down")
        return self

    def rotation(self) -> np.ndarray:
        """Camera axes in the table frame, OpenCV convention (columns: x right, y down, z forward), no roll."""
        pos = np.array(self.position_m, dtype=float)
        forward = np.array(self.look_at_m, dtype=float) - pos
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        return np.column_stack([right, np.cross(forward, right), forward])


class ObstacleConfig(_Block):
    """A prism standing on the table: a convex polygon in the table frame (vertices in order) and its height."""

    vertices_m: tuple[tuple[float, float], ...] = Field(min_length=3, max_length=64)
    height_m: float = Field(default=0.1, gt=0, le=2)

    @field_validator("vertices_m")
    @classmethod
    def _convex(cls, vertices: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        n = len(vertices)
        crosses = []
        for i in range(n):
            (x0, y0), (x1, y1), (x2, y2) = vertices[i], vertices[(i + 1) % n], vertices[(i + 2) % n]
            crosses.append((x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1))
        if not (all(c > 0 for c in crosses) or all(c < 0 for c in crosses)):
            raise ValueError("must be a convex polygon with its vertices in order (no repeated or collinear points)")
        return vertices

    @classmethod
    def rectangle(
        cls, x_m: float, y_m: float, size_x_m: float, size_y_m: float, yaw_rad: float = 0.0, height_m: float = 0.1
    ) -> ObstacleConfig:
        pose = SE2Pose.of(x_m, y_m, yaw_rad)
        hx, hy = size_x_m / 2, size_y_m / 2
        corners = [pose.transform_point(sx * hx, sy * hy) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        return cls(vertices_m=tuple(corners), height_m=height_m)


class ZonesConfig(_Block):
    """The nested zones around the table centre (thesis 3.2.3): unrestricted pushes in the inner zone; in the
    safety zone only pushes heading for the centre (within the tolerance); beyond it the emergency zone. The radii
    are assumptions (the thesis gives none): a box centred in the safety zone stays on the 0.7 m wide table (its
    half-diagonal is 0.14 m)."""

    inner_radius_m: float = Field(default=0.12, gt=0, le=3)
    safety_radius_m: float = Field(default=0.20, gt=0, le=3)
    toward_centre_tolerance_rad: float = Field(default=math.radians(20), gt=0, le=math.pi, description="thesis 3.2.3")

    @field_validator("safety_radius_m")
    @classmethod
    def _nested(cls, value: float, info: ValidationInfo) -> float:
        inner = info.data.get("inner_radius_m")
        if inner is not None and value <= inner:
            raise ValueError(f"must be larger than inner_radius_m ({inner})")
        return value

    def zone_of(self, x_m: float, y_m: float) -> Zone:
        r = math.hypot(x_m, y_m)
        if not math.isfinite(r):
            raise ValueError(f"no zone for a non-finite position ({x_m}, {y_m})")
        return "inner" if r <= self.inner_radius_m else "safety" if r <= self.safety_radius_m else "emergency"

    def heads_for_centre(self, x_m: float, y_m: float, direction_rad: float) -> bool:
        """Whether a push from (x, y) heading `direction_rad` (table frame) points at the table centre within
        the tolerance."""
        if not all(math.isfinite(v) for v in (x_m, y_m, direction_rad)):
            return False
        to_centre = math.atan2(-y_m, -x_m)
        return abs(wrap_angle(direction_rad - to_centre)) <= self.toward_centre_tolerance_rad


class CellConfig(_Block):
    table: TableConfig = TableConfig()
    robot: RobotMountConfig = RobotMountConfig()
    box: BoxConfig = BoxConfig()
    tags: TagLayoutConfig = TagLayoutConfig()
    camera: CameraMountConfig = CameraMountConfig()
    obstacles: tuple[ObstacleConfig, ...] = Field(default=(), max_length=64)
    zones: ZonesConfig = ZonesConfig()

    @model_validator(mode="after")
    def _fits_on_the_table(self) -> CellConfig:
        hl, hw = self.table.length_m / 2, self.table.width_m / 2
        b = self.box
        if abs(b.start_x_m) > hl or abs(b.start_y_m) > hw:
            raise ValueError(f"box.start ({b.start_x_m:g}, {b.start_y_m:g}) m is off the {2 * hl:g} x {2 * hw:g} table")
        if self.zones.safety_radius_m > math.hypot(hl, hw):
            raise ValueError(f"zones.safety_radius_m ({self.zones.safety_radius_m:g}) reaches past the table corners")
        return self

    def bundle_tag_centres_m(self) -> tuple[tuple[float, float, float], ...]:
        """Centres of the mount-plate tags' surfaces in the table frame, in the order of `bundle_tag_ids`: one
        per plate corner, the printed tag `bundle_edge_margin_m` from both plate edges."""
        r, t = self.robot, self.tags
        inset = r.mount_plate_size_m / 2 - t.printed_size_m(t.bundle_tag_size_m) / 2 - t.bundle_edge_margin_m
        top = r.mount_plate_thickness_m + t.tag_thickness_m
        base = r.base_pose
        corners = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        return tuple((*base.transform_point(sx * inset, sy * inset), top) for sx, sy in corners)

    @property
    def box_tag_height_m(self) -> float:
        """The box tag's surface above the table top (the box top plus the printed paper)."""
        return self.box.height_m + self.tags.tag_thickness_m
