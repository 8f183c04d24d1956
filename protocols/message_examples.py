"""One valid example of every bus message type: the contract tests put each through codec and MCAP (and fail when
a type has none), and `pushlab bench fuzz` mutates them into hostile payloads."""

from __future__ import annotations

from protocols.messages import (
    ArmState,
    BoardPlaced,
    BoardPlacement,
    BusProbe,
    CameraFrameHeader,
    CameraIntrinsics,
    ClockReply,
    ClockRequest,
    ContactReport,
    DeniedOperation,
    ExecuteReply,
    ExecuteRequest,
    ExecutionProgress,
    FrameReply,
    FrameRequest,
    Heartbeat,
    HostClock,
    HostReport,
    HubStatus,
    JoinReply,
    JoinRequest,
    KeyLoss,
    LocalizeRequest,
    LogEvent,
    Message,
    ModelAnnouncement,
    ObjectPose,
    ObstaclePolygon,
    ObstaclesPlaced,
    ObstaclesPlacement,
    ParkReply,
    ParkRequest,
    Plan,
    PlanReply,
    PlanRequest,
    PlanTree,
    Pose3D,
    PredictReply,
    PredictRequest,
    PushRequest,
    PushResult,
    PushSample,
    PushSpec,
    ResetObjectReply,
    ResetObjectRequest,
    SE2Pose,
    ServiceStatus,
    TransitReport,
)

POSE = SE2Pose(x_m=0.12, y_m=-0.05, yaw_rad=1.2)
OBSTACLE = ObstaclePolygon(vertices_m=((0.0, -0.1), (0.06, -0.1), (0.06, 0.1), (0.0, 0.1)))
SPEC = PushSpec(
    border_param=0.37,
    approach_x_m=0.115,
    approach_y_m=0.02,
    approach_normal_rad=3.14159,
    push_angle_rad=-0.4,
    distance_m=0.03,
)

EXAMPLES: dict[type[Message], Message] = {
    Heartbeat: Heartbeat(service="sim", pid=4242, seq=7, period_s=0.5, state="degraded", detail="render slow"),
    ServiceStatus: ServiceStatus(
        service="robot",
        state="restarting",
        pid=None,
        restarts=2,
        last_heartbeat_age_s=None,
        exit_code=-9,
        detail="exited with SIGKILL",
        host="cell",
    ),
    HostReport: HostReport(
        host="cell",
        agent_pid=5150,
        seq=12,
        statuses=(
            ServiceStatus(service="sim", state="running", pid=5151, restarts=0, last_heartbeat_age_s=0.2, host="cell"),
        ),
        clock_offset_ns=2.0e9,
        clock_error_bound_ns=4.1e4,
        hub_silent_s=0.3,
        link_losses=1,
    ),
    JoinRequest: JoinRequest(host="cell", lab_digest="ab" * 32, agent_pid=5150, services=("sim", "robot")),
    JoinReply: JoinReply(
        host="cell",
        agent_pid=5150,
        accepted=False,
        reason="lab file differs",
        session_id="demo-20261221-1",
        services=("sim",),
    ),
    TransitReport: TransitReport(
        received_count=120_431,
        lost_count=37,
        out_of_order_count=0,
        keys=(KeyLoss(key="pushlab/demo/explorer/heartbeat", lost_count=20),),
        hosts=(HostClock(host="cell", offset_ns=2.0e9, error_bound_ns=4.1e4),),
    ),
    ClockRequest: ClockRequest(sent_ns=1_766_000_000_000_000_000),
    ClockReply: ClockReply(
        sent_ns=1_766_000_000_000_000_000,
        hub_received_ns=1_765_999_998_000_100_000,
        hub_sent_ns=1_765_999_998_000_150_000,
    ),
    HubStatus: HubStatus(
        listen=("tcp/127.0.0.1:7447", "tls/0.0.0.0:7448"),
        access_control=True,
        pid=4243,
        denied_total=6,
        denied=(
            DeniedOperation(role="viewer", operation="Put", key="pushlab/demo/robot/execute_push", count=5),
            DeniedOperation(role="viewer", operation="Query", key="pushlab/demo/robot/execute_push", count=1),
        ),
    ),
    ArmState: ArmState(
        joint_positions_rad=(0.0, -1.57, 1.2, -1.2, -1.57, 0.0),
        joint_velocities_rad_s=(0.0, 0.01, 0.0, 0.0, 0.0, 0.0),
        tcp_pose=Pose3D(x_m=0.4, y_m=-0.1, z_m=0.2, rx_rad=3.14, ry_rad=0.0, rz_rad=0.0),
        robot_mode=7,
        safety_mode=1,
        protective_stop=False,
        program_running=True,
        steady=False,
    ),
    CameraFrameHeader: CameraFrameHeader(
        camera="front",
        seq=12,
        width_px=4,
        height_px=3,
        encoding="rgb8",
        intrinsics=CameraIntrinsics(fx_px=600.0, fy_px=601.0, cx_px=2.0, cy_px=1.5, distortion=(0.1, -0.2, 0, 0, 0.01)),
    ),
    ObjectPose: ObjectPose(object_id="box", pose=POSE, quality=0.93, settled=True, source="camera"),
    LocalizeRequest: LocalizeRequest(object_id="box", settle_timeout_s=3.0),
    PushRequest: PushRequest(request_id="r-1", object_pose=POSE, push=SPEC, snapshots=True),
    PushResult: PushResult(
        request_id="r-1", ok=True, started_ns=10, contact_ns=20, finished_ns=30, snapshot_seqs=(41, 42)
    ),
    ParkRequest: ParkRequest(reason="localize timed out"),
    ParkReply: ParkReply(ok=False, reason="the arm is protectively stopped"),
    PushSample: PushSample(
        sample_id="p1-000001",
        dataset="protocol1",
        protocol=1,
        object_variant="A",
        zone="safety",
        push=SPEC,
        start_pose=POSE,
        result_pose=SE2Pose(x_m=0.15, y_m=-0.05, yaw_rad=1.25),
        session="20261212-061600-demo",
        robot="r0",
        start_stamp_ns=1,
        push_started_ns=2,
        contact_ns=3,
        push_finished_ns=4,
        rejections_count=2,
        interventions_count=1,
        localize_retries_count=1,
        snapshot_files=(
            "snapshots/p1-000001_before.jpg",
            "snapshots/p1-000001_contact.jpg",
            "snapshots/p1-000001_after.jpg",
        ),
    ),
    Plan: Plan(
        plan_id="plan-1",
        strategy="chained",
        start=POSE,
        goal=SE2Pose(x_m=0.3, y_m=0.1, yaw_rad=0.0),
        pushes=(SPEC, SPEC),
        predicted_poses=(POSE, POSE),
        exact=True,
        planning_time_s=0.12,
        planner="RRT",
        model_id="hybrid-1a2b3c4du-s0",
        obstacles=(OBSTACLE,),
        tree=PlanTree(poses=((0.1, 0.2, 0.0), (0.12, 0.2, 0.05)), parents=(-1, 0)),
    ),
    PlanRequest: PlanRequest(
        request_id="plan-request-1", start=POSE, goal=SE2Pose(x_m=0.3, y_m=0.1, yaw_rad=0.0), obstacles=(OBSTACLE,)
    ),
    ObstaclesPlacement: ObstaclesPlacement(on_table=True),
    ObstaclesPlaced: ObstaclesPlaced(on_table=True, obstacles_count=1),
    PlanReply: PlanReply(request_id="plan-request-1", ok=False, reason="no exact solution within 3 s"),
    ExecuteRequest: ExecuteRequest(
        request_id="execute-1", goal=SE2Pose(x_m=0.1, y_m=0.0, yaw_rad=0.5), executor="mpc", max_pushes_count=40
    ),
    ExecutionProgress: ExecutionProgress(
        request_id="execute-1", state="pushing", pushes_count=3, plans_count=1, pose=POSE, distance_to_goal=0.2
    ),
    ExecuteReply: ExecuteReply(
        request_id="execute-1",
        reached=True,
        pushes_count=12,
        plans_count=3,
        reused_plans_count=1,
        final_pose=POSE,
        distance_to_goal=0.03,
        planning_time_s=1.5,
        trajectory=(POSE, POSE),
    ),
    ModelAnnouncement: ModelAnnouncement(
        model_id="n2-abc",
        architecture="N2",
        artifact_path="models/n2-abc.pt",
        datasets=("protocol1", "protocol2"),
        validation_loss_se2=0.0123,
    ),
    PredictRequest: PredictRequest(
        model_id="ensemble-1a2b3c4du-s0",
        pushes=((0.0, -0.081, 1.5708, 0.1, 0.02),),
        with_covariance=True,
        box_poses=((0.02, -0.05, 0.3),),
    ),
    PredictReply: PredictReply(
        model_id="ensemble-1a2b3c4du-s0",
        transforms=((0.001, 0.018, 0.02),),
        covariances=((4e-6, 0.0, 0.0, 0.0, 4e-6, 1e-6, 0.0, 1e-6, 1e-4),),
    ),
    LogEvent: LogEvent(
        service="explorer",
        level="warning",
        event="safety_zone",
        message="object near edge",
        fields={"zone": "safety"},
    ),
    BusProbe: BusProbe(seq=3, body="xyz"),
    ResetObjectRequest: ResetObjectRequest(pose=POSE, reason="left the safety zone"),
    ResetObjectReply: ResetObjectReply(reset_count=2, pose=POSE),
    FrameRequest: FrameRequest(purpose="snapshot 2: contact"),
    FrameReply: FrameReply(seq=41, frame_stamp_ns=123),
    BoardPlacement: BoardPlacement(visible=True, position_m=(0.0, -0.3, 0.4), rotation_rad=(1.2, 0.1, 0.0)),
    BoardPlaced: BoardPlaced(visible=True),
    ContactReport: ContactReport(kind="pusher_box", geom="pusher", point_box_m=(0.03, -0.081), box_pose=POSE),
}


def all_message_types() -> list[type[Message]]:
    found: list[type[Message]] = []
    stack = list(Message.__subclasses__())
    while stack:
        cls = stack.pop()
        found.append(cls)
        stack.extend(cls.__subclasses__())
    return sorted(set(found), key=lambda c: c.__name__)
