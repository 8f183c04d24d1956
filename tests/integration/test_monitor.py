"""`pushlab monitor` against a live bus: it shows health, rates and latest state, and never publishes."""

from __future__ import annotations

import subprocess
import threading

from lab_config import load_lab_config
from protocols import topics
from protocols.message_examples import EXAMPLES
from protocols.messages import Heartbeat
from services.runtime.service_processes import hub_bus
from tests.helpers import PYTHON, REPO, write_lab_config

LAB = "watched"


def test_monitor_shows_the_lab_and_publishes_nothing(tmp_path):
    cfg = write_lab_config(tmp_path, "", lab_id=LAB)
    lab = load_lab_config(cfg)
    endpoint = lab.bus.hub_endpoint
    seen_keys = set()
    stop = threading.Event()
    with hub_bus(lab, "sim") as bus:  # the lab's hub, access control on: the monitor logs in as a viewer
        bus.subscribe_raw("**", lambda key, payload: seen_keys.add(key))

        def lab_traffic():
            seq = 0
            while not stop.is_set():
                bus.publish(topics.HEARTBEAT, Heartbeat(service="sim", pid=99, seq=seq, period_s=0.1))
                bus.publish(topics.ARM_STATE, EXAMPLES[topics.ARM_STATE.model])
                bus.publish(topics.OBJECT_POSE, EXAMPLES[topics.OBJECT_POSE.model])
                seq += 1
                stop.wait(0.1)

        thread = threading.Thread(target=lab_traffic)
        thread.start()
        try:
            out = subprocess.run(
                [
                    PYTHON,
                    "-m",
                    "services.tools.cli",
                    "monitor",
                    "--config",
                    str(cfg),
                    "--connect",
                    endpoint,
                    "--lab-id",
                    LAB,
                    "--once",
                    "--duration-s",
                    "1.5",
                ],
                cwd=REPO,
                capture_output=True,
                text=True,
                timeout=60,
            )
        finally:
            stop.set()
            thread.join()
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "sim" in text and "ok" in text
    assert "robot/arm_state" in text and "camera/object_pose" in text
    assert "(0.400, -0.100, 0.200) m" in text
    assert "x 0.120 m  y -0.050 m  yaw 1.200 rad" in text
    assert all(key.startswith(f"pushlab/{LAB}/sim/") or "/robot/" in key or "/camera/" in key for key in seen_keys)
    assert not any("/monitor/" in key for key in seen_keys)
