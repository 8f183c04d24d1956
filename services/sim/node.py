"""Sim bus wiring: camera frames and ground truth out, reset and render requests in."""

from __future__ import annotations

import logging

from protocols import topics
from protocols.messages import (
    BoardPlaced,
    BoardPlacement,
    CameraFrameHeader,
    ContactReport,
    FrameReply,
    FrameRequest,
    ObjectPose,
    ObstaclesPlaced,
    ObstaclesPlacement,
    ResetObjectReply,
    ResetObjectRequest,
    SE2Pose,
)
from services.runtime.service_node import ServiceNode
from services.sim.config import SimConfig
from services.sim.sim_runner import SimRunner

log = logging.getLogger("pushlab.sim")


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, SimConfig)
    bus = node.bus
    frames = bus.publisher(topics.CAMERA_FRAME)
    truth = bus.publisher(topics.GROUND_TRUTH_POSE)

    def publish_frame(header: CameraFrameHeader, data: bytes) -> None:
        frames.put_frame(header, data)

    def on_event(event: str, message: str) -> None:
        node.event("warning" if event in ("protective_stop", "rtde_watchdog") else "info", event, message)

    contacts = bus.publisher(topics.CONTACT_REPORT)

    def on_contact(kind: str, geom: str, point: tuple[float, float], box: SE2Pose) -> None:
        contacts.put(ContactReport(kind=kind, geom=geom, point_box_m=point, box_pose=box))

    cell = node.lab.cell
    runner = SimRunner(cell, config, publish_frame, on_event, on_contact)

    def reset(request: ResetObjectRequest) -> ResetObjectReply:
        pose = request.pose or cell.box.start_pose
        count = runner.reset_object(pose)
        log.info("object reset #%d to %s (%s)", count, pose, request.reason or "no reason given")
        return ResetObjectReply(reset_count=count, pose=pose)

    def place_board(request: BoardPlacement) -> BoardPlaced:
        runner.place_board(request.visible, request.position_m, request.rotation_rad)
        return BoardPlaced(visible=request.visible)

    def place_obstacles(request: ObstaclesPlacement) -> ObstaclesPlaced:
        count = runner.place_obstacles(request.on_table)
        on_event("obstacles_placed", f"{count} obstacle(s) {'on' if request.on_table else 'off'} the table")
        return ObstaclesPlaced(on_table=request.on_table, obstacles_count=count)

    def render(request: FrameRequest) -> FrameReply:
        seq, stamp = runner.request_frame()
        return FrameReply(seq=seq, frame_stamp_ns=stamp)

    runner.start()
    node.count_rejections(lambda: runner.status().rtde_protocol_errors)
    try:
        bus.serve(topics.RESET_OBJECT, reset)
        bus.serve(topics.RENDER_FRAME, render)
        bus.serve(topics.PLACE_BOARD, place_board)
        bus.serve(topics.PLACE_OBSTACLES, place_obstacles)
        node.ready(f"RTDE on {config.rtde.host}")
        period = 1.0 / config.ground_truth_rate_hz
        while not node.stop.wait(period):
            status = runner.status()
            truth.put(ObjectPose(pose=runner.box_pose(), quality=1.0, settled=status.arm_steady, source="ground_truth"))
            if status.renderer_error is not None:
                raise RuntimeError(f"camera renderer failed: {status.renderer_error}")
            node.set_health("ok", status.summary())
    finally:
        runner.close()
