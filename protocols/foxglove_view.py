"""The session log as Foxglove shows it: beside the typed JSON channels, the recorder writes the lab as a 3-D
scene (`foxglove.SceneUpdate`: table, zones, obstacles, the box as the camera sees it and as it truly is, the
current plan and its tree) and as frames (`foxglove.FrameTransforms`: table -> box, box_true, robot base, TCP).
Schemas and encodings are the `foxglove-sdk` package's own (protobuf); the recorder's one MCAP writer writes
them (two writers on one file lose data silently). Every scene message is a whole state, not a delta, so a
viewer that joins late, or drops messages, still shows the lab as it is.

`FoxgloveView.update(key, message)` takes the lab's typed messages as they are logged and returns the Foxglove
messages to add, at most one scene per `min_period_ns` (transforms follow every pose)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from protocols import topics
from protocols.messages import ArmState, Message, ObjectPose, ObstaclesPlaced, Plan, SE2Pose

if TYPE_CHECKING:
    from lab_config.cell import CellConfig

SCENE_TOPIC = "/foxglove/scene"
TF_TOPIC = "/foxglove/tf"
ROLE = "foxglove"
TABLE_FRAME = "table"
#: the message types the view draws from
FOXGLOVE_INPUTS: frozenset[type[Message]] = frozenset({ObjectPose, Plan, ArmState, ObstaclesPlaced})


def _schema_of(kind: str) -> tuple[str, str, bytes]:
    import foxglove.messages as fm

    schema = getattr(fm, kind).get_schema()
    return schema.name, schema.encoding, bytes(schema.data)


def schemas() -> dict[str, tuple[str, str, bytes]]:
    """Channel topic -> (schema name, schema encoding, schema data) of the Foxglove channels."""
    return {SCENE_TOPIC: _schema_of("SceneUpdate"), TF_TOPIC: _schema_of("FrameTransforms")}


def _quat_z(yaw_rad: float) -> Any:
    import foxglove.messages as fm

    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def _pose(x: float, y: float, z: float, yaw: float) -> Any:
    import foxglove.messages as fm

    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=_quat_z(yaw))


def _stamp(ns: int) -> Any:
    import foxglove.messages as fm

    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


@dataclass
class FoxgloveView:
    cell: CellConfig
    min_period_ns: int = 100_000_000  # at most 10 scenes a second
    estimate: SE2Pose | None = None
    truth: SE2Pose | None = None
    tcp: tuple[float, float, float] | None = None  # base frame
    plan: Plan | None = None
    obstacles_on_table: bool = True
    _last_scene_ns: int = field(default=-(10**18), repr=False)

    def update(self, key: str, message: Message, log_time_ns: int) -> list[tuple[str, bytes]]:
        """The Foxglove messages (topic, encoded bytes) this logged message brings, maybe none."""
        name = key.rsplit("/", 2)
        topic = "/".join(name[-2:])
        changed = False
        if isinstance(message, ObjectPose) and topic == f"camera/{topics.OBJECT_POSE.name}":
            self.estimate, changed = message.pose, True
        elif isinstance(message, ObjectPose) and topic == f"sim/{topics.GROUND_TRUTH_POSE.name}":
            self.truth, changed = message.pose, True
        elif isinstance(message, Plan):
            self.plan, changed = message, True
        elif isinstance(message, ObstaclesPlaced):
            self.obstacles_on_table, changed = message.on_table, True
        elif isinstance(message, ArmState):
            p = message.tcp_pose
            self.tcp = (p.x_m, p.y_m, p.z_m)
            return [(TF_TOPIC, self.transforms(log_time_ns))]
        if not changed:
            return []
        out = [(TF_TOPIC, self.transforms(log_time_ns))]
        if log_time_ns - self._last_scene_ns >= self.min_period_ns or isinstance(message, (Plan, ObstaclesPlaced)):
            self._last_scene_ns = log_time_ns
            out.append((SCENE_TOPIC, self.scene(log_time_ns)))
        return out

    # --- frames ----------------------------------------------------------------------------------------------
    def transforms(self, stamp_ns: int) -> bytes:
        import foxglove.messages as fm

        r = self.cell.robot
        base = r.base_pose

        def tf(child: str, parent: str, x: float, y: float, z: float, yaw: float) -> Any:
            return fm.FrameTransform(
                timestamp=_stamp(stamp_ns), parent_frame_id=parent, child_frame_id=child,
                translation=fm.Vector3(x=x, y=y, z=z), rotation=_quat_z(yaw),
            )  # fmt: skip

        h = self.cell.box.height_m / 2
        items = [tf("robot_base", TABLE_FRAME, base.x_m, base.y_m, r.base_height_m, base.yaw_rad)]
        if self.estimate is not None:
            items.append(tf("box", TABLE_FRAME, self.estimate.x_m, self.estimate.y_m, h, self.estimate.yaw_rad))
        if self.truth is not None:
            items.append(tf("box_true", TABLE_FRAME, self.truth.x_m, self.truth.y_m, h, self.truth.yaw_rad))
        if self.tcp is not None:
            items.append(tf("tcp", "robot_base", *self.tcp, 0.0))
        return bytes(fm.FrameTransforms(transforms=items).encode())

    # --- the scene -------------------------------------------------------------------------------------------
    def scene(self, stamp_ns: int) -> bytes:
        import foxglove.messages as fm

        c = self.cell
        t = _stamp(stamp_ns)
        colour = {
            "table": fm.Color(r=0.85, g=0.8, b=0.7, a=1.0), "obstacle": fm.Color(r=0.3, g=0.35, b=0.6, a=1.0),
            "box": fm.Color(r=0.9, g=0.6, b=0.2, a=0.8), "truth": fm.Color(r=0.2, g=0.8, b=0.3, a=0.35),
            "inner": fm.Color(r=0.2, g=0.6, b=0.2, a=1.0), "safety": fm.Color(r=0.9, g=0.6, b=0.1, a=1.0),
            "plan": fm.Color(r=0.5, g=0.2, b=0.8, a=1.0), "tree": fm.Color(r=0.5, g=0.5, b=0.5, a=0.5),
        }  # fmt: skip

        def entity(ident: str, **parts: Any) -> Any:
            return fm.SceneEntity(timestamp=t, frame_id=TABLE_FRAME, id=ident, frame_locked=True, **parts)

        def loop(points: list[tuple[float, float]], z: float, col: Any, width: float = 0.003) -> Any:
            return fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineLoop, pose=_pose(0, 0, 0, 0), thickness=width,
                scale_invariant=False, points=[fm.Point3(x=x, y=y, z=z) for x, y in points], color=col,
            )  # fmt: skip

        table = fm.CubePrimitive(
            pose=_pose(0.0, 0.0, -0.01, 0.0),
            size=fm.Vector3(x=c.table.length_m, y=c.table.width_m, z=0.02),
            color=colour["table"],
        )
        zones = [
            loop(
                [(r * math.cos(a), r * math.sin(a)) for a in (2 * math.pi * i / 48 for i in range(48))],
                0.001,
                colour[name],
            )
            for name, r in (("inner", c.zones.inner_radius_m), ("safety", c.zones.safety_radius_m))
        ]
        entities = [entity("table", cubes=[table]), entity("zones", lines=zones)]
        for i, o in enumerate(c.obstacles if self.obstacles_on_table else ()):
            entities.append(
                entity(
                    f"obstacle{i}",
                    lines=[loop(list(o.vertices_m), o.height_m, colour["obstacle"])],
                    triangles=[self._prism_top(o.vertices_m, o.height_m, colour["obstacle"])],
                )
            )
        for ident, pose, col in (("box", self.estimate, "box"), ("box_true", self.truth, "truth")):
            if pose is not None:
                cube = fm.CubePrimitive(
                    pose=_pose(pose.x_m, pose.y_m, c.box.height_m / 2, pose.yaw_rad),
                    size=fm.Vector3(x=c.box.length_m, y=c.box.width_m, z=c.box.height_m),
                    color=colour[col],
                )
                entities.append(entity(ident, cubes=[cube]))
        if self.plan is not None:
            entities += self._plan_entities(entity, colour)
        return bytes(fm.SceneUpdate(entities=entities).encode())

    @staticmethod
    def _prism_top(vertices: tuple[tuple[float, float], ...], height: float, col: Any) -> Any:
        import foxglove.messages as fm

        fan = [
            fm.Point3(x=p[0], y=p[1], z=height)
            for i in range(1, len(vertices) - 1)
            for p in (vertices[0], vertices[i], vertices[i + 1])
        ]
        return fm.TriangleListPrimitive(pose=_pose(0, 0, 0, 0), points=fan, color=col)

    def _plan_entities(self, entity: Any, colour: dict[str, Any]) -> list[Any]:
        import foxglove.messages as fm

        plan = self.plan
        assert plan is not None
        z = 0.002
        poses = [plan.start, *plan.predicted_poses]
        path = fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineStrip, pose=_pose(0, 0, 0, 0), thickness=0.004, scale_invariant=False,
            points=[fm.Point3(x=p.x_m, y=p.y_m, z=z) for p in poses], color=colour["plan"],
        )  # fmt: skip
        goal = fm.ArrowPrimitive(
            pose=_pose(plan.goal.x_m, plan.goal.y_m, z, plan.goal.yaw_rad), shaft_length=0.06, shaft_diameter=0.006,
            head_length=0.02, head_diameter=0.015, color=colour["plan"],
        )  # fmt: skip
        out = [entity("plan", lines=[path], arrows=[goal])]
        if plan.tree is not None and plan.tree.poses:
            pts = []
            for child, parent in enumerate(plan.tree.parents):
                if 0 <= parent < len(plan.tree.poses):
                    a, b = plan.tree.poses[parent], plan.tree.poses[child]
                    pts += [fm.Point3(x=a[0], y=a[1], z=z), fm.Point3(x=b[0], y=b[1], z=z)]
            tree = fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineList, pose=_pose(0, 0, 0, 0), thickness=0.001,
                scale_invariant=False, points=pts, color=colour["tree"],
            )  # fmt: skip
            out.append(entity("plan_tree", lines=[tree]))
        return out
