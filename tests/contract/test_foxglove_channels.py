"""The session log's Foxglove channels: the scene (`foxglove.SceneUpdate`) and frames (`foxglove.FrameTransforms`)
written by the log writer beside the JSON channels, read back and decoded with the schemas' own descriptors
(protobuf, as Foxglove does); `pushlab logs info` lists them; replay leaves them out (they are not bus messages)."""

from __future__ import annotations

import io
import subprocess
import sys

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from lab_config import load_lab_config
from lab_config.cell import ObstacleConfig
from protocols import codec
from protocols.foxglove_view import SCENE_TOPIC, TF_TOPIC, FoxgloveView
from protocols.mcap_log import SessionLogWriter, read_bus_messages
from protocols.message_examples import EXAMPLES
from protocols.messages import ObjectPose, ObstaclesPlaced, Plan, SE2Pose
from tests.helpers import REPO

CELL = load_lab_config().cell.model_copy(update={"obstacles": (ObstacleConfig.rectangle(0.0, -0.12, 0.06, 0.2),)})


def _decoder(schema_name: str, data: bytes):
    files = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _log(tmp_path) -> bytes:
    stream = io.BytesIO()
    writer = SessionLogWriter(stream, foxglove=FoxgloveView(CELL, obstacles_on_table=False))
    estimate = ObjectPose(pose=SE2Pose.of(0.1, 0.05, 0.3), quality=1.0, settled=True)
    truth = ObjectPose(pose=SE2Pose.of(0.102, 0.049, 0.31), quality=1.0, source="ground_truth")
    writer.write("pushlab/t/camera/object_pose", codec.encode(estimate), 1_000_000_000)
    writer.write("pushlab/t/sim/ground_truth_pose", codec.encode(truth), 1_050_000_000)
    placed = ObstaclesPlaced(on_table=True, obstacles_count=1)
    writer.write("pushlab/t/sim/place_obstacles/reply", codec.encode(placed), 2_000_000_000)
    writer.write("pushlab/t/planner/plans", codec.encode(EXAMPLES[Plan]), 3_000_000_000)
    writer.finish()
    path = tmp_path / "t.mcap"
    path.write_bytes(stream.getvalue())
    return stream.getvalue()


def test_scene_and_frames_decode_with_their_own_schemas(tmp_path):
    data = _log(tmp_path)
    reader = make_reader(io.BytesIO(data))
    scenes, frames = [], []
    for schema, channel, message in reader.iter_messages(topics=[SCENE_TOPIC, TF_TOPIC]):
        assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
        decoded = _decoder(schema.name, schema.data).FromString(message.data)
        (scenes if channel.topic == SCENE_TOPIC else frames).append((schema.name, decoded))
    assert {n for n, _ in scenes} == {"foxglove.SceneUpdate"} and {n for n, _ in frames} == {"foxglove.FrameTransforms"}
    first_ids = {e.id for e in scenes[0][1].entities}
    assert {"table", "zones", "box"} <= first_ids and "obstacle0" not in first_ids, "the wall starts off the table"
    last = {e.id: e for e in scenes[-1][1].entities}
    assert {"table", "zones", "box", "box_true", "obstacle0", "plan", "plan_tree"} <= set(last)
    box = last["box"].cubes[0]
    assert abs(box.pose.position.x - 0.1) < 1e-9 and abs(box.size.x - CELL.box.length_m) < 1e-9
    assert len(last["plan"].lines[0].points) == len(EXAMPLES[Plan].predicted_poses) + 1
    children = {t.child_frame_id: t for _, f in frames for t in f.transforms}
    assert {"robot_base", "box", "box_true"} <= set(children)
    assert children["box"].parent_frame_id == "table" and abs(children["box"].translation.y - 0.05) < 1e-9


def test_logs_info_lists_the_foxglove_channels_and_bus_readers_see_them_as_such(tmp_path):
    _log(tmp_path)
    roles = {m.key: (m.role, m.schema_name) for m in read_bus_messages(tmp_path / "t.mcap")}
    assert roles[SCENE_TOPIC] == ("foxglove", "foxglove.SceneUpdate")
    assert roles["pushlab/t/camera/object_pose"][0] == "message"
    info = subprocess.run(
        [sys.executable, "-m", "services.tools.cli", "logs", "info", str(tmp_path / "t.mcap")],
        cwd=REPO, capture_output=True, text=True, timeout=60, env={"COLUMNS": "200", "PATH": ""},
    )  # fmt: skip
    assert info.returncode == 0, info.stdout + info.stderr
    assert (
        SCENE_TOPIC in info.stdout
        and "foxglove.SceneUpdate" in info.stdout
        and "foxglove.FrameTransforms" in info.stdout
    )
