"""The learner's commands as a user runs them: `pushlab train` writes artifacts the predictor loads, `pushlab
report models` writes its figures and summary, `pushlab bench predict` ends with its goal line, and bad input
gets a clear refusal."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from protocols.push_predictor import PushPredictor
from tests.helpers import REPO

FIXTURE = REPO / "datasets" / "fixtures" / "protocol2-400"
PNG = b"\x89PNG\r\n\x1a\n"


def pushlab(*args: str, timeout_s: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.tools.cli", *args], cwd=REPO, capture_output=True, text=True,
        timeout=timeout_s,
        env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin", "COLUMNS": "160"},
    )  # fmt: skip


def test_train_writes_artifacts_the_planner_can_load(tmp_path: Path) -> None:
    run = pushlab("train", str(FIXTURE), "--models", "analytic,B0", "--out", str(tmp_path))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "no motion" in run.stdout and "analytic" in run.stdout
    folders = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    assert [f.name.split("-")[0] for f in folders] == ["B0", "analytic"]
    for folder in folders:
        predictor = PushPredictor.load(folder)
        assert predictor.artifact.manifest.metrics["test_se2_m"] > 0
        assert predictor.predict_one((0.0, -0.081, 1.5708, 0.0, 0.02))[1] > 0.005  # pushed along +y
    # a planner loads them with neither torch nor the learner (nor any service) imported
    paths = [str(f) for f in folders]
    probe = (
        "import sys; from pathlib import Path; from protocols.push_predictor import PushPredictor; "
        f"[PushPredictor.load(Path(p)).predict_one((0.0, -0.081, 1.5708, 0.0, 0.02)) for p in {paths}]; "
        "bad = [m for m in sys.modules if m == 'torch' or m.startswith('services')]; assert not bad, bad"
    )
    check = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr


def test_train_refuses_unknown_models_and_broken_datasets(tmp_path: Path) -> None:
    run = pushlab("train", str(FIXTURE), "--models", "N9")
    assert run.returncode == 2 and "N9" in run.stdout + run.stderr
    broken = tmp_path / "broken"
    shutil.copytree(FIXTURE, broken)
    part = next((broken / "samples").glob("*.parquet"))
    part.write_bytes(part.read_bytes()[:200])
    run = pushlab("train", str(broken), "--models", "B0", "--out", str(tmp_path / "m"))
    assert run.returncode == 2 and part.name in run.stdout + run.stderr
    assert not (tmp_path / "m").exists()


def test_report_models_writes_the_figures_and_the_goals(tmp_path: Path) -> None:
    """A goal set to fail (`--goal floor_factor=0.001`): the line names it and the command exits 1."""
    run = pushlab("report", "models", str(FIXTURE), "--quick", "--runs", "1", "--floor-repeats", "2", "--out",
                  str(tmp_path), "--goal", "floor_factor=0.001", "--transfer", str(FIXTURE), "--transfer-runs", "1",
                  "--transfer-test-pushes", "200", timeout_s=600)  # fmt: skip
    assert run.returncode == 1, run.stdout[-3000:] + run.stderr[-3000:]
    last = run.stdout.strip().splitlines()[-1]
    assert last.startswith("goal (") and ": NOT met: the best model (chosen on validation) within 0.001x" in last
    for name in ("model_errors", "learning_curve", "validation_curves", "feature_map", "approach_rotation",
                 "approach_effects", "reliability", "repeat_spread", "pose_inputs", "transfer"):  # fmt: skip
        data = (tmp_path / f"{name}.png").read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {m["model"] for m in summary["models"]} == {"analytic", "hybrid", "B0", "N1", "N2"}
    assert {m["filtered"] for m in summary["models"]} == {True, False}
    assert summary["noise_floor"]["recorded"]["se2_m"] > 0
    assert summary["goal"] == last and summary["best_on_validation"] in {m["model"] for m in summary["models"]}
    # the models with uncertainty: each calibrated on the test set, each with a spread for the repeated pushes
    probabilistic = {m["model"]: m for m in summary["uncertainty"]["models"]}
    assert set(probabilistic) == {summary["best_on_validation"] + "+const", "ensemble", "hetero", "GP"}
    for m in probabilistic.values():
        coverage = m["test"]["coverage"]
        assert set(coverage) == {"x_t_m", "y_t_m", "yaw_t_rad", "joint"} and 0 < coverage["joint"]["0.95"] <= 1
        assert m["test"]["pushes_count"] == 80 and len(m["repeat_predicted_std"]) == 2
        assert m["tail_dof"] is None or 2 < m["tail_dof"] <= 30  # the law the recalibration chose
    for key in ("the best probabilistic model's", "68 % and 95 % coverage", "NLL of hetero or ensemble"):
        assert key in last
    # the box's pose as input: with and without it, on the same split (--quick: one kind of each family)
    pose = summary["pose"]
    assert {m["model"] for m in pose["models"]} == {"hybrid", "N1", "GP"}
    assert all(m["with_test_se2_m"] > 0 and m["without_test_se2_m"] > 0 for m in pose["models"])
    assert "with the box's pose as input" in last and f"{pose['best_with']} with pose" in last
    # transfer (here to the same object: the machinery, not a finding): 30 and 100 of its pushes, 200 to test
    transfer = summary["transfer"]
    assert transfer["test_pushes"] == 200 and [m["model"] for m in transfer["models"]] == ["hybrid", "N1"]
    for m in transfer["models"]:
        assert [p["pushes"] for p in m["points"]] == [30, 100] and m["unchanged_se2_m"] > 0
        assert all(len(p["adapted_se2_m"]) == len(p["alone_se2_m"]) == 1 for p in m["points"])
    assert "adapted beats alone and unchanged on object A (mean of 1 runs)" in last


def test_report_models_refuses_a_transfer_dataset_too_small_before_training(tmp_path: Path) -> None:
    run = pushlab("report", "models", str(FIXTURE), "--quick", "--out", str(tmp_path), "--transfer", str(FIXTURE))
    assert run.returncode == 2 and "400 pushes; the transfer needs 500 to test and 100 to adapt with" in run.stdout
    assert "Traceback" not in run.stdout + run.stderr and not (tmp_path / "summary.json").exists()


def test_bench_predict_ends_with_its_goal_line_and_exits_1_when_not_met() -> None:
    run = pushlab("bench", "predict", "--goal", "ratio=1000")  # a thousand times a bare pass: cannot be met
    last = run.stdout.strip().splitlines()[-1]
    assert last.startswith("goal (predictor >= 1000x") and ": NOT met: single: predictor >= 1000x" in last, run.stdout
    assert run.returncode == 1


def test_search_and_bench_refuse_what_is_not_there(tmp_path: Path) -> None:
    for url, why in (("nonsense://x", "Can't load plugin"), ("postgresql+psycopg2://u@127.0.0.1:1/db", "refused")):
        run = pushlab("search", str(FIXTURE), "--trials", "1", "--storage", url)
        assert run.returncode == 2 and f"search storage '{url}'" in run.stdout and why in run.stdout, run.stdout
        assert "Traceback" not in run.stdout + run.stderr
    run = pushlab("bench", "predict", str(tmp_path / "none"))
    assert run.returncode == 2 and "not a model artifact" in run.stdout and "Traceback" not in run.stderr
