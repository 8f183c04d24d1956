"""The planner as a process beside the sim, robot and camera processes: `planner/plan` answers with a plan it
also publishes (with its tree); `planner/execute` runs multi-step MPC through the robot's `execute_push` and the
camera's `localize` until the camera's pose is within the goal threshold (the executor's rule), and the sim's
ground truth is there too, give or take the camera's error; progress on the bus; hostile requests get error
replies naming what is wrong and the node goes on; a second execution while one runs is told 'busy'."""

from __future__ import annotations

import threading

from protocols import topics
from protocols.bus import BusError
from protocols.messages import ExecuteRequest, ExecutionProgress, ObjectPose, Plan, PlanRequest, SE2Pose
from protocols.se2 import se2_distance
from tests.helpers import CAMERA_SE2_TOLERANCE_M, wait_for
from tests.lab_processes import lab_service, running_cell

ADDRESS = "127.0.0.50"


def test_plan_and_execute_over_the_bus(tmp_path, planner_artifact):
    with running_cell(tmp_path, ADDRESS, real_time_factor=4.0) as sim:
        lock = threading.Lock()
        plans: list[Plan] = []
        progress: list[ExecutionProgress] = []
        truths: list[ObjectPose] = []
        sim.bus.subscribe(topics.PLAN, lambda m, k: (lock.acquire(), plans.append(m), lock.release()))
        sim.bus.subscribe(topics.EXECUTION_PROGRESS, lambda m, k: (lock.acquire(), progress.append(m), lock.release()))
        sim.bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: (lock.acquire(), truths.append(m), lock.release()))
        # the plan's time limit a bound (OMPL stops at the first exact solution), not a loaded host's CPU share
        with lab_service(sim, "planner", f'model_dir = "{planner_artifact}"\nplan_time_limit_s = 20.0'):
            start, goal = SE2Pose.of(0.0, 0.0, 0.0), SE2Pose.of(0.08, 0.02, 0.0)
            wait_for(lambda: _plans(sim, start, goal), 60, "the planner answering plan queries")
            reply = sim.bus.query(
                topics.PLAN_PUSHES, PlanRequest(request_id="p1", start=start, goal=goal), timeout_s=30
            )
            assert reply.ok and reply.plan is not None and reply.plan.exact
            assert len(reply.plan.pushes) == len(reply.plan.predicted_poses) > 0
            assert se2_distance(reply.plan.predicted_poses[-1], goal) <= 0.05
            assert reply.plan.tree is not None and len(reply.plan.tree.poses) >= 2
            wait_for(lambda: any(p.plan_id == reply.plan.plan_id for p in plans), 10, "the plan on planner/plans")

            for payload in (b"{not json", b'{"request_id": "x", "goal": {"x_m": NaN, "y_m": 0, "yaw_rad": 0}}'):
                assert "bad request" in _error_of(sim, payload)
            off_table = ExecuteRequest(request_id="e0", goal=SE2Pose.of(2.0, 0.0, 0.0))
            refused = sim.bus.query(topics.EXECUTE_PLAN, off_table, timeout_s=30)
            assert not refused.reached and "off the table" in refused.reason and refused.pushes_count == 0

            results = {}

            def execute(request_id: str) -> None:
                request = ExecuteRequest(request_id=request_id, goal=goal, executor="multi_step", max_pushes_count=40)
                results[request_id] = sim.bus.query(topics.EXECUTE_PLAN, request, timeout_s=300)

            first = threading.Thread(target=execute, args=("e1",))
            first.start()
            wait_for(lambda: any(p.request_id == "e1" for p in progress), 30, "progress of the execution")
            execute("e2")  # while e1 runs
            first.join(timeout=300)
            assert not results["e2"].reached and "busy" in results["e2"].reason
            done = results["e1"]
            assert done.reached, done.reason
            assert done.final_pose is not None and se2_distance(done.final_pose, goal) <= 0.05
            assert done.pushes_count >= 1 and len(done.trajectory) == done.pushes_count + 1

            def states() -> list[str]:
                with lock:
                    return [p.state for p in progress if p.request_id == "e1"]

            # the last progress message and the reply travel different ways: the reply may come first
            wait_for(lambda: states()[-1:] == ["reached"], 10, "the execution's last progress message")
            assert states()[0] == "localizing" and "pushing" in states()
            with lock:
                seen = len(truths)
            wait_for(lambda: len(truths) > seen, 10, "the sim's ground truth after the execution")
            with lock:
                truth = truths[-1].pose
            assert se2_distance(truth, goal) <= 0.05 + CAMERA_SE2_TOLERANCE_M, "the sim's ground truth at the goal"
            wait_for(lambda: any(p.plan_id.startswith("e1-plan") for p in plans), 10, "the execution's plans published")


def _plans(sim, start: SE2Pose, goal: SE2Pose) -> bool:
    try:
        request = PlanRequest(request_id="probe", start=start, goal=goal, include_tree=False)
        return sim.bus.query(topics.PLAN_PUSHES, request, timeout_s=5).plan is not None
    except BusError:
        return False


def _error_of(sim, payload: bytes) -> str:
    """The error reply a raw (hostile) payload on planner/execute gets."""
    for reply in sim.bus.session.get(topics.EXECUTE_PLAN.key(sim.lab.lab.lab_id), payload=payload, timeout=10):
        return reply.err.payload.to_string() if reply.err is not None else "answered: " + str(reply.ok.payload)
    return "no reply"
