from protocols import codec, topics
from protocols.messages import ArmState, Heartbeat, ObjectPose, Pose3D, PushSample, PushSpec, SE2Pose
from services.tools.monitor.lab_view import LabView

LAB = "lab"


def _arm(stop=False):
    return ArmState(
        joint_positions_rad=(0,) * 6,
        joint_velocities_rad_s=(0,) * 6,
        tcp_pose=Pose3D(x_m=0.1, y_m=0.2, z_m=0.3, rx_rad=0, ry_rad=0, rz_rad=0),
        robot_mode=7,
        safety_mode=1,
        protective_stop=stop,
        program_running=True,
    )


def test_heartbeats_make_services_alive_then_silent():
    view = LabView(LAB)
    beat = Heartbeat(service="sim", pid=1, seq=0, period_s=0.5)
    view.observe(topics.HEARTBEAT.key(LAB, "sim"), codec.encode(beat), now_s=10.0)
    assert view.services["sim"].alive(10.5)
    assert not view.services["sim"].alive(12.5)


def test_latest_state_sample_count_and_rates():
    view = LabView(LAB)
    pose = ObjectPose(pose=SE2Pose(x_m=0.1, y_m=0.0, yaw_rad=0.2), quality=0.9)
    spec = PushSpec(
        border_param=0.1,
        approach_x_m=0.1,
        approach_y_m=0,
        approach_normal_rad=3.14,
        push_angle_rad=0.1,
        distance_m=0.03,
    )
    sample = PushSample(
        sample_id="s1",
        dataset="d",
        protocol=1,
        object_variant="A",
        zone="inner",
        push=spec,
        start_pose=pose.pose,
        result_pose=pose.pose,
    )
    for i in range(11):
        view.observe(topics.ARM_STATE.key(LAB), codec.encode(_arm(stop=i == 10)), now_s=i * 0.1)
    view.observe(topics.OBJECT_POSE.key(LAB), codec.encode(pose), now_s=1.0)
    view.observe(topics.GROUND_TRUTH_POSE.key(LAB), codec.encode(pose.model_copy(update={"quality": 1.0})), 1.0)
    view.observe(topics.PUSH_SAMPLE.key(LAB), codec.encode(sample), now_s=1.0)
    view.observe(topics.PUSH_SAMPLE.key(LAB), b"{broken", now_s=1.0)
    assert view.arm is not None and view.arm.protective_stop
    assert view.object_pose == pose  # ground truth does not overwrite the camera's estimate
    assert view.sample_count == 1 and view.invalid_count == 1
    rows = {k: (c, r) for k, c, r in view.key_rows(now_s=1.0)}
    assert rows["robot/arm_state"][0] == 11
    assert 9.0 < rows["robot/arm_state"][1] < 12.0


def test_the_hubs_refusals_show_in_the_view():
    from rich.console import Console

    from protocols.message_examples import EXAMPLES
    from protocols.messages import HubStatus
    from services.tools.monitor.render import render

    view = LabView(LAB)
    view.observe(topics.HUB_STATUS.key(LAB), codec.encode(EXAMPLES[HubStatus]), now_s=1.0)
    assert view.hub is not None and view.hub.denied_total == 6
    console = Console(width=200, record=True)
    console.print(render(view, 1.0, "tcp/127.0.0.1:7447"))
    text = console.export_text()
    assert "access control on, 6 refused; most: viewer Put pushlab/demo/robot/execute_push x5" in text
