"""Wiring declarations: the service READMEs' tables are the generated ones, the bus refuses what a service did
not declare, `pushlab graph` draws the lab, and a new service plugs in with its own folder and one registry line."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from lab_config import parse_lab_config
from lab_config import service_registry as registry
from protocols import topics
from protocols.bus import Bus, UndeclaredTopic
from protocols.messages import LogEvent, ObjectPose, SE2Pose
from services.camera.wiring import WIRING as CAMERA
from services.launcher import lab_graph
from tests.helpers import PYTHON, REPO


@pytest.mark.parametrize("sw", lab_graph.package_wirings(), ids=lambda sw: sw.name)
def test_each_service_readme_carries_its_generated_table(sw):
    readme = REPO / sw.module.replace(".", "/") / "README.md"
    assert lab_graph.readme_table(sw) in readme.read_text(), f"run `pushlab graph --readmes` ({readme})"


def test_the_bus_refuses_what_a_service_did_not_declare():
    bus = Bus("t", "camera", wiring=CAMERA)  # never opened: the check comes first
    with pytest.raises(UndeclaredTopic, match=r"camera publishes 'ground_truth_pose'.*services/camera/wiring\.py"):
        bus.publish(topics.GROUND_TRUTH_POSE, ObjectPose(pose=SE2Pose.identity(), quality=1.0))
    with pytest.raises(UndeclaredTopic, match="camera serves 'execute_push'"):
        bus.serve(topics.EXECUTE_PUSH, lambda request: request)
    with pytest.raises(UndeclaredTopic, match="camera subscribes to 'pushlab/t/\\*\\*'"):
        bus.subscribe_raw("pushlab/t/**", lambda key, payload: None)
    assert CAMERA.may_publish(topics.EVENT) and CAMERA.may_subscribe(topics.CAMERA_FRAME)
    with pytest.raises(Exception, match="not open"):  # declared: passes the check, then needs a session
        bus.publish(topics.EVENT, LogEvent(service="camera", level="info", event="x"))


def test_graph_prints_the_default_labs_wiring_and_writes_mermaid(tmp_path):
    files = ["--mermaid", str(tmp_path / "lab.mmd"), "--dot", str(tmp_path / "lab.dot")]
    out = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "graph", *files], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    for expected in ("sim/camera_frame", "robot/execute_push", "camera/localize", "sim -> camera", "recorder"):
        assert expected in out.stdout, expected
    mmd = (tmp_path / "lab.mmd").read_text()
    assert mmd.startswith("flowchart LR") and 'sim -->|"camera_frame: CameraFrameHeader"| camera' in mmd
    assert (tmp_path / "lab.dot").read_text().startswith("digraph lab {")


def test_a_new_service_needs_only_its_folder_and_one_registry_line(monkeypatch):
    """The ticker fixture is a service package of its own (config, node, wiring, __main__); registering it is
    one line, then the lab_config, the wiring and the graph all know it."""
    monkeypatch.setitem(registry.SERVICE_MODULES, "ticker", "tests.fixtures.ticker_service")
    lab = parse_lab_config({"lab": {"lab_id": "t"}, "services": {"ticker": {"burst_count": 3}}}, source="t.toml")
    assert lab.services["ticker"].burst_count == 3  # type: ignore[attr-defined]
    services = lab_graph.lab_wirings(lab)
    ticker = next(sw for sw in services if sw.name == "ticker")
    assert ("publishes", "`pushlab/t/ticker/event`") in [r[:2] for r in lab_graph.rows(ticker, "t")]
    assert any(e.source == "ticker" and e.target == "launcher" for e in lab_graph.edges(services))
    folder = Path(REPO / "tests/fixtures/ticker_service")
    assert sorted(p.name for p in folder.glob("*.py")) == [
        "__init__.py",
        "__main__.py",
        "config.py",
        "node.py",
        "wiring.py",
    ]


def test_building_the_command_line_imports_no_simulator_sdk_or_learner():
    probe = (
        "import sys; from services.runtime.commands import build_parser; from services.tools.cli import discover; "
        "build_parser(discover(), '');"
        "heavy = ('mujoco', 'cv2', 'torch', 'optuna', 'ompl', 'rtde_control', 'pupil_apriltags', 'matplotlib', "
        "'pyarrow', 'mcap'); print(','.join(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([PYTHON, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"imported while building the parser: {out.stdout}"


@pytest.mark.parametrize(
    "package", sorted(p.parent.name for p in (REPO / "services").glob("*/__main__.py")), ids=lambda p: p
)
def test_every_service_package_runs_with_python_dash_m(package):
    out = subprocess.run(
        [PYTHON, "-m", f"services.{package}", "--help"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout
