"""`pushlab demo --quick` end to end (every service a process: explore, learn, plan, execute), with the explorer and
then the learner (mid-training) killed, and its outputs agree with each other: the dataset's rows are the push
samples of the session MCAP, the model errors on the page are the artifacts' own, the MPC reached the goal or the
page says why not, every figure it names exists."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import pytest

from protocols import codec, push_dataset
from protocols.foxglove_view import SCENE_TOPIC, TF_TOPIC
from protocols.mcap_log import read_bus_messages
from protocols.messages import LearningProgress, ModelAnnouncement
from protocols.model_artifact import load_artifact
from services.runtime.python_process import start_python, stop_process
from services.runtime.service_processes import lab_file_text, sim_sections
from tests.helpers import REPO, needs, trainer_processes, wait_for

ADDRESS = "127.0.0.51"
# the whole loop, smaller than --quick's 120 pushes and up to 150 MPC pushes (there 240 CPU-s, 250 s wall): every
# phase and output is the same kind, the MPC gives up sooner (the page says so; reaching a goal: the plan bench test)
PUSHES = 30
KILL_AT_ROWS = 10
MPC_PUSHES = 6
ONLINE_FIRST = 12  # the online learner's first version (the default 50 is beyond this demo's pushes)


@dataclass(frozen=True)
class DemoRun:
    out: Path
    stdout: str
    returncode: int
    learner_killed_ns: int  # when the learner was killed mid-training (wall clock, the session log's)
    rows_at_learner_kill: int


@pytest.fixture(scope="module")
def quick_demo(tmp_path_factory: pytest.TempPathFactory) -> DemoRun:
    """One `pushlab demo --quick` with the explorer killed mid-exploration, for this module's tests."""
    tmp_path = tmp_path_factory.mktemp("demo")
    sections = (
        sim_sections(ADDRESS, 0.0) + f'[services.robot]\narm_host = "{ADDRESS}"\n[services.camera]\n'
        "[services.recorder]\nflush_period_s = 0.5\n"
        f"[services.planner]\nmax_pushes_count = {MPC_PUSHES}\n"
        f"[services.learner.online]\nfirst_after_count = {ONLINE_FIRST}\n"
    )
    config = tmp_path / "lab.toml"
    config.write_text(lab_file_text(tmp_path, "demotest", sections))
    out = tmp_path / "demo"
    demo = start_python(
        "services.tools.cli", "demo", "--quick", "--pushes", str(PUSHES), "--config", str(config), "--out", str(out),
        cwd=REPO, stdout=subprocess.PIPE, text=True, env={**os.environ, "COLUMNS": "160"},
    )  # fmt: skip
    try:
        # a crash mid-exploration: the launcher restarts the explorer, the demo goes on and reports it
        rows = KILL_AT_ROWS
        wait_for(lambda: _rows(out / "dataset") >= rows or demo.poll() is not None, 240, f"{rows} explored pushes")
        explorer = wait_for(lambda: _service_process("explorer", config), 10, "the explorer process")
        assert isinstance(explorer, psutil.Process)
        explorer.kill()
        # the learner killed mid-training (its first online version): exploring goes on, the restarted learner
        # learns from the dataset it finds
        learner = wait_for(lambda: _service_process("learner", config), 10, "the learner process")
        assert isinstance(learner, psutil.Process)
        wait_for(lambda: trainer_processes(learner.pid) or demo.poll() is not None, 240, "the online trainer at work")
        killed_ns, rows_then = time.time_ns(), _rows(out / "dataset")
        with contextlib.suppress(psutil.NoSuchProcess):  # gone already (the demo ended): the test says what is missing
            learner.kill()
        stdout, _ = demo.communicate(timeout=420)
    finally:
        stop_process(demo)  # reaped however the wait above ended
    return DemoRun(out, stdout, demo.returncode, killed_ns, rows_then)


def test_quick_demo_runs_the_whole_loop_and_its_outputs_agree(quick_demo: DemoRun) -> None:
    out, stdout = quick_demo.out, quick_demo.stdout
    assert quick_demo.returncode == 0, stdout[-6000:]
    summary = json.loads((out / "summary.json").read_text())
    page = (out / "report.html").read_text()
    assert summary["error"] == ""
    rows = push_dataset.read_table(out / "dataset").num_rows
    assert rows == summary["dataset_rows"] == summary["mcap_push_samples"] >= PUSHES
    for name in ("analytic", "B0", "N2"):
        manifest = load_artifact(Path(summary["models"][name]["folder"])).manifest
        assert summary["models"][name]["test_se2_m"] == manifest.metrics["test_se2_m"]
        assert f"{name}: test SE(2) error {1000 * manifest.metrics['test_se2_m']:.1f} mm" in page
    u = summary["uncertainty"]  # the GP, calibrated on the same test pushes, and the GP with the box's pose
    assert u["model"] == "GP" and u["test_se2_m"] > 0 and u["pose_test_se2_m"] > 0 and np.isfinite(u["nll"])
    assert 0 <= u["joint_coverage"]["0.68"] <= u["joint_coverage"]["0.95"] <= 1
    assert len(u["joint_reliability"]) == len(u["reliability_levels"]) and u["joint_reliability"] == sorted(
        u["joint_reliability"]
    )
    assert f"GP (with uncertainty): test SE(2) error {1000 * u['test_se2_m']:.1f} mm, NLL {u['nll']:.2f}" in page
    mpc = summary["mpc"]
    assert mpc is not None and 1 <= mpc["pushes"] <= MPC_PUSHES
    assert mpc["true_distance_to_goal"] is not None, "the sim's ground truth after the execution"
    assert mpc["reached"] == (mpc["true_distance_to_goal"] <= 0.05), "the verdict is the truth's"
    assert mpc["reached"] or "did not reach the goal" in page
    assert summary["open_loop"] is not None and summary["open_loop"]["pushes"] >= 1
    for figure in summary["figures"]:
        assert (out / figure).stat().st_size > 5_000 and figure in page
    assert {"planning_tree", "executed_vs_planned", "models", "timings", "online_learning"} <= {
        Path(f).stem for f in summary["figures"]
    }
    # learning online while exploring: a version at ONLINE_FIRST pushes; the cap ends exploring (the rule needs
    # versions in a row without improvement)
    versions = summary["online_learning"]
    assert versions and versions[0]["pushes_seen"] >= ONLINE_FIRST and versions[0]["accepted"], versions
    assert summary["exploration_stop"] == "" and f"exploring ended at its cap of {PUSHES} pushes" in page
    assert list(Path(summary["session"]).glob("*.mcap")), "the session log is in the demo folder"
    assert Path(summary["session"]).parent == out.resolve()
    assert "report:" in stdout
    logged = Counter(m.key for mcap in Path(summary["session"]).glob("*.mcap") for m in read_bus_messages(mcap)
                     if m.role == "foxglove")  # fmt: skip
    assert logged[SCENE_TOPIC] > 10 and logged[TF_TOPIC] > 10, "the session log has the Foxglove scene and frames"
    # the kill above: one restart at least (a loaded host may have the launcher restart a late-beating one too)
    restarts = summary["restarts"].get("explorer", 0)
    assert restarts >= 1 and f"explorer {restarts}" in page, summary["restarts"]


def test_a_learner_killed_mid_training_stops_no_push_trains_again_and_announces_no_version_twice(
    quick_demo: DemoRun,
) -> None:
    out = quick_demo.out
    assert quick_demo.returncode == 0, quick_demo.stdout[-6000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["restarts"].get("learner", 0) >= 1, summary["restarts"]
    assert quick_demo.rows_at_learner_kill < summary["dataset_rows"], "exploring went on without the learner"
    logged = [m for mcap in sorted(Path(summary["session"]).glob("*.mcap")) for m in read_bus_messages(mcap)]
    after = [codec.decode(LearningProgress, m.payload) for m in logged
             if m.key.endswith("/learner/progress") and m.log_time_ns > quick_demo.learner_killed_ns]  # fmt: skip
    assert after, "no version from the restarted learner"
    assert after[0].pushes_seen >= quick_demo.rows_at_learner_kill, "it learned from the dataset it found"
    announced = [codec.decode(ModelAnnouncement, m.payload).model_id for m in logged
                 if m.key.endswith("/learner/model")]  # fmt: skip
    assert announced and len(announced) == len(set(announced)), f"a version announced twice: {announced}"
    for folder in (p for p in (out / "models").iterdir() if p.is_dir()):
        load_artifact(folder)  # every version whole: none half-written by the killed trainer


def test_the_report_page_renders_in_a_browser(quick_demo: DemoRun, tmp_path: Path) -> None:
    """The report as a browser shows it: headless Chromium (Debian's `chromium` package) saves a screenshot."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    needs(None if browser else "no Chromium here (apt-get install chromium): the report page is not rendered")
    assert browser is not None and quick_demo.returncode == 0
    page, png = quick_demo.out / "report.html", tmp_path / "report.png"
    done = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
         f"--screenshot={png}", "--window-size=1300,2400", page.resolve().as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert png.stat().st_size > 50_000, "a page with its figures, not a blank one"


def _rows(dataset: Path) -> int:
    try:
        return push_dataset.sample_counts(push_dataset.read_table(dataset)).get("samples", 0)
    except (push_dataset.DatasetFormatError, OSError, ValueError):
        return 0


def _service_process(name: str, config: Path) -> psutil.Process | None:
    for proc in psutil.process_iter(["cmdline"]):
        cmd = proc.info["cmdline"] or []
        if f"services.{name}" in cmd and any(str(config.parent) in c for c in cmd):
            return proc
    return None
