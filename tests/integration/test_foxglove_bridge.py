"""`pushlab foxglove`'s bridge: a WebSocket client speaking `foxglove.sdk.v1` sees a read-only server (no
capabilities), every channel advertised as it connects (the scene with its protobuf schema), and, once
subscribed, the lab's box pose from the bus in a `foxglove.SceneUpdate` it decodes with that schema; a client's
attempt to publish is refused with a status naming the missing capability."""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time

import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from protocols import topics
from protocols.foxglove_view import SCENE_TOPIC
from protocols.messages import ObjectPose, SE2Pose
from services.runtime.service_processes import free_port, throwaway_lab
from services.tools.monitor.foxglove_bridge import CHANNEL_TOPICS, FoxgloveBridge, run_bridge
from tests.helpers import wait_for


def _decoder(name: str, schema_b64: str):
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def test_a_foxglove_client_sees_the_lab_read_only(tmp_path):
    port = free_port()
    with throwaway_lab("fgtest", "", tmp_path) as (lab, bus, _path):
        stop = threading.Event()
        ready: list[FoxgloveBridge] = []
        thread = threading.Thread(
            target=run_bridge, args=(lab, lab.bus.hub_endpoint, lab.lab.lab_id, "127.0.0.1", port, stop, ready.append)
        )
        thread.start()
        try:
            wait_for(lambda: ready, 20, "the bridge's start")

            def publish(x: float) -> None:
                bus.publish(topics.OBJECT_POSE, ObjectPose(pose=SE2Pose.of(x, 0.02, 0.1), quality=1.0, settled=True))

            scene = asyncio.run(_client(port, publish))
        finally:
            stop.set()
            thread.join(timeout=20)
    ids = {e.id for e in scene.entities}
    assert {"table", "zones", "box"} <= ids
    box = next(e for e in scene.entities if e.id == "box").cubes[0]
    assert box.pose.position.x == pytest.approx(0.11, abs=1e-9)


async def _client(port: int, publish) -> object:
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert info["op"] == "serverInfo" and info["capabilities"] == []
        advertised = json.loads(await asyncio.wait_for(ws.recv(), 10))  # every channel, before any message
        assert advertised["op"] == "advertise", advertised
        channels = {c["topic"]: c for c in advertised["channels"]}
        assert set(CHANNEL_TOPICS) <= set(channels), sorted(channels)
        channel = channels[SCENE_TOPIC]
        assert channel["encoding"] == "protobuf" and channel["schemaName"] == "foxglove.SceneUpdate"
        decode = _decoder(channel["schemaName"], channel["schema"])
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
        await ws.send(json.dumps({"op": "advertise", "channels": [{"id": 1, "topic": "/hack", "encoding": "json",
                                                                   "schemaName": "x"}]}))  # fmt: skip
        refused, scene = None, None
        deadline = time.monotonic() + 30
        while (refused is None or scene is None) and time.monotonic() < deadline:
            publish(0.11)
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.3)  # the scene is rate-limited to 10 a second
            except TimeoutError:
                continue
            if isinstance(msg, bytes) and msg[0] == 0x01:
                sub_id, _log_time = struct.unpack_from("<IQ", msg, 1)
                assert sub_id == 7
                update = decode.FromString(msg[13:])
                box = next((e for e in update.entities if e.id == "box"), None)
                if box is not None and abs(box.cubes[0].pose.position.x - 0.11) < 1e-9:
                    scene = update
            elif isinstance(msg, str) and json.loads(msg).get("op") == "status":
                refused = json.loads(msg)["message"]
        assert refused is not None and "clientpublish" in refused.lower(), f"the advertise not refused: {refused}"
        assert scene is not None, "no scene with the box at x = 0.11 arrived"
        return scene


def test_the_shipped_layout_shows_what_the_bridge_publishes():
    from pathlib import Path

    from protocols.foxglove_view import TF_TOPIC
    from services.tools.monitor.foxglove_bridge import IMAGE_TOPIC, MODELS_TOPIC, PROGRESS_TOPIC, RATES_TOPIC

    layout = json.loads((Path(__file__).parents[2] / "lab_config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    assert set(panels["3D!lab"]["topics"]) == {SCENE_TOPIC, TF_TOPIC}
    assert panels["Image!camera"]["imageMode"]["imageTopic"] == IMAGE_TOPIC
    plotted = {p["value"].split(".")[0] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]}
    assert plotted == {RATES_TOPIC, MODELS_TOPIC, PROGRESS_TOPIC}

    def leaves(node: object) -> set[str]:
        return {node} if isinstance(node, str) else leaves(node["first"]) | leaves(node["second"])  # type: ignore[index]

    assert leaves(layout["layout"]) == set(panels), "every panel is placed, and only those"
