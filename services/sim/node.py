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
    ResetObjectReply,
    ResetObjectRequest,
    SE2Pose,
)
from services.service_node import ServiceNode
from services.sim.config import SimConfig
from services.sim.physics import BoxPose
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
        node.event("warning" if event == "protective_stop" else "info", event, message)

    contacts = bus.publisher(topics.CONTACT_REPORT)

    def on_contact(kind: str, geom: str, point: tuple[float, float], box: BoxPose) -> None:
        contacts.put(
            ContactReport(
                kind=kind, geom=geom, point_box_m=point, box_pose=SE2Pose(x_m=box.x_m, y_m=box.y_m, yaw_rad=box.yaw_rad)
            )
        )

    runner = SimRunner(config, publish_frame, on_event, on_contact)

    def reset(request: ResetObjectRequest) -> ResetObjectReply:
        b = config.box
        pose = request.pose or SE2Pose(x_m=b.start_x_m, y_m=b.start_y_m, yaw_rad=b.start_yaw_rad)
        count = runner.reset_object(pose.x_m, pose.y_m, pose.yaw_rad)
        log.info("object reset #%d to %s (%s)", count, pose, request.reason or "no reason given")
        return ResetObjectReply(reset_count=count, pose=pose)

    def place_board(request: BoardPlacement) -> BoardPlaced:
        runner.place_board(request.visible, request.position_m, request.rotation_rad)
        return BoardPlaced(visible=request.visible)

    def render(request: FrameRequest) -> FrameReply:
        seq, stamp = runner.request_frame()
        return FrameReply(seq=seq, frame_stamp_ns=stamp)

    runner.start()
    try:
        bus.serve(topics.RESET_OBJECT, reset)
        bus.serve(topics.RENDER_FRAME, render)
        bus.serve(topics.PLACE_BOARD, place_board)
        node.ready(f"RTDE on {config.rtde.host}")
        period = 1.0 / config.ground_truth_rate_hz
        while not node.stop.wait(period):
            box = runner.box_pose()
            truth.put(
                ObjectPose(
                    pose=SE2Pose(x_m=box.x_m, y_m=box.y_m, yaw_rad=box.yaw_rad),
                    quality=1.0,
                    settled=runner.controller.steady,
                    source="ground_truth",
                )
            )
            if runner.renderer.error is not None:
                raise RuntimeError(f"camera renderer failed: {runner.renderer.error}")
            s = runner.stats
            gap = runner.server.stats.max_stream_gap_s if runner.server else 0.0
            node.set_health(
                "ok",
                f"t={s.sim_time_s:.1f} s, rtf {s.real_time_factor:.2f}, resets {s.resets}, "
                f"protective stops {s.protective_stops}, max RTDE gap {gap * 1000:.0f} ms",
            )
    finally:
        runner.close()
