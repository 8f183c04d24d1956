"""`pushlab logs info|cat|replay` on a session log, replay onto a real bus."""

from __future__ import annotations

import json
import subprocess
import threading

from lab_config import load_lab_config
from protocols import codec, topics
from protocols.mcap_log import SessionLogWriter
from protocols.message_examples import EXAMPLES
from services.runtime.service_processes import hub_bus
from tests.helpers import PYTHON, REPO, wait_for, write_lab_config

LAB = "review"


def _pushlab(*args, timeout=60):
    return subprocess.run(
        [PYTHON, "-m", "services.tools.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout
    )


def _session_log(path, n=20):
    beat = EXAMPLES[topics.HEARTBEAT.model]
    arm = EXAMPLES[topics.ARM_STATE.model]
    header = EXAMPLES[topics.CAMERA_FRAME.model]
    with open(path, "wb") as stream:
        writer = SessionLogWriter(stream)
        for i in range(n):
            t = 1_000_000_000 + i * 10_000_000  # 100 Hz over 0.2 s
            writer.write(topics.HEARTBEAT.key(LAB, "sim"), codec.encode(beat), t)
            writer.write(topics.ARM_STATE.key(LAB), codec.encode(arm), t)
        writer.write(topics.CAMERA_FRAME.key(LAB), codec.encode_frame(header, bytes(36)), t)
        writer.write(topics.ARM_STATE.key(LAB), b"garbage", t)
        writer.finish()


def test_info_lists_channels_counts_and_rates(tmp_path):
    path = tmp_path / "s.mcap"
    _session_log(path)
    out = _pushlab("logs", "info", str(path))
    assert out.returncode == 0, out.stderr
    assert "42 messages" in out.stdout
    assert "pushlab/review/robot/arm_state" in out.stdout and "ArmState" in out.stdout
    assert "rejected" in out.stdout
    row = next(line for line in out.stdout.splitlines() if "robot/arm_state " in line and "ArmState" in line)
    assert "20" in row and "100.0" in row


def test_cat_filters_by_key_expression_and_summarises_frames(tmp_path):
    path = tmp_path / "s.mcap"
    _session_log(path)
    out = _pushlab("logs", "cat", str(path), "--key", "pushlab/*/sim/**")
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 21
    frame = lines[-1]
    assert frame["key"] == "pushlab/review/sim/camera_frame" and frame["image_bytes"] == 36
    assert frame["frame"]["width_px"] == 4
    assert lines[0]["type"] == "Heartbeat" and lines[0]["message"]["service"] == "sim"
    limited = _pushlab("logs", "cat", str(path), "--limit", "3")
    assert len(limited.stdout.splitlines()) == 3


def test_replay_puts_every_valid_message_back_on_the_bus(tmp_path):
    path = tmp_path / "s.mcap"
    _session_log(path)
    cfg = write_lab_config(tmp_path, "", lab_id="other")
    lab = load_lab_config(cfg)
    got = []
    lock = threading.Lock()

    def on_raw(key, payload):
        with lock:
            got.append((key, payload))

    with hub_bus(lab, "hub") as bus:  # the lab's hub, access control on: replay logs in as the operator
        bus.subscribe_raw("pushlab/other/**", on_raw)
        replay = ("logs", "replay", str(path), "--rate", "0", "--config", str(cfg), "--lab-id", "other")
        out = _pushlab(*replay)
        assert out.returncode == 0, out.stderr
        assert "replayed 41 messages" in out.stdout
        wait_for(lambda: len(got) == 41, 10, "41 replayed messages")
    keys = {k for k, _ in got}
    assert keys == {
        "pushlab/other/sim/heartbeat",
        "pushlab/other/robot/arm_state",
        "pushlab/other/sim/camera_frame",
    }
    frame = next(p for k, p in got if k.endswith("camera_frame"))
    header, data = codec.decode_frame(frame)
    assert header == EXAMPLES[topics.CAMERA_FRAME.model] and data == bytes(36)


def test_a_missing_file_is_a_clear_error(tmp_path):
    out = _pushlab("logs", "info", str(tmp_path / "nope.mcap"))
    assert out.returncode == 2 and "no such file" in out.stdout and "Traceback" not in out.stdout + out.stderr


def test_a_file_that_is_not_mcap_is_a_clear_error(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(bytes(range(256)) * 4)
    for command in ("info", "cat"):
        out = _pushlab("logs", command, str(junk))
        assert out.returncode == 2
        assert "not an MCAP file" in out.stdout + out.stderr and "Traceback" not in out.stdout + out.stderr
