"""`pushlab bench bus` runs end to end with two processes and prints its comparison (figures not judged)."""

import os
import subprocess

from tests.conftest import PYTHON, REPO


def test_bench_bus_prints_both_modes_and_the_ratio():
    out = subprocess.run(
        [PYTHON, "-m", "services.cli", "bench", "bus", "--count", "50", "--throughput-count", "300"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "raw zenoh" in out.stdout and "typed bus" in out.stdout
    assert "p50 typed/raw" in out.stdout and "typed/raw throughput" in out.stdout
    assert "1000 B body:" in out.stdout


def _bench(*args: str) -> str:
    out = subprocess.run(
        [PYTHON, "-m", "services.cli", "bench", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "COLUMNS": "200"},  # rich tables unwrapped
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_bench_sim_compares_ur_rtde_with_in_process():
    text = _bench("sim", "--repeats", "1")
    assert "in-process (no protocol)" in text and "through ur_rtde" in text and "ur_rtde / in-process:" in text


def test_bench_localize_prints_both_pipelines_and_detector_rates(tmp_path):
    text = _bench("localize", "--poses", "3", "--frames-per-pose", "2", "--plot", str(tmp_path / "errors.png"))
    assert (tmp_path / "errors.png").stat().st_size > 1000
    assert "calibration: fx" in text and "single tag PnP" in text and "bundle + calibration" in text
    assert "pupil" in text and "opencv_refined" in text


def test_bench_push_measures_contacts_against_approach_points():
    text = _bench("push", "--pushes", "2")
    assert "pushes answered ok" in text and "2 / 2" in text and "first contact vs approach point" in text


def test_bench_fidelity_prints_the_sweep_the_reference_the_noise_spread_and_a_verdict(tmp_path):
    text = _bench(
        "fidelity", "--yaw-step-deg", "90", "--repeats", "2", "--models", "corners", "--plot", str(tmp_path / "f.png")
    )
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert "yaw sweep" in text and "quasi-static reference" in text and "repeats of one push" in text
    assert "steps per second" in text and "goal (" in text and ("met" in text.splitlines()[-1])


def test_bench_fuzz_keeps_a_running_lab_up_and_counts_every_rejection():
    """The small version of `pushlab bench fuzz` (the full one: 10,000 per key, 100,000 RTDE packets)."""
    text = _bench("fuzz", "--per-key", "40", "--rtde-packets", "1500", "--dashboard-lines", "50")
    assert "malformed payloads on 35 stream keys" in text and "1,400" in text  # 40 x 35
    assert "400 answered 'bad request'" in text  # 40 x 10 queryables (the learner's and the planner's too)
    assert "push after the fuzz" in text and "problem:" not in text
    assert text.strip().splitlines()[-1].endswith(": met"), text[-3000:]


def test_bench_explore_prints_the_floor_one_robot_a_farm_and_a_verdict():
    out = subprocess.run(
        [PYTHON, "-m", "services.cli", "bench", "explore", "--pushes", "10", "--farm-pushes", "10",
         "--floor-pushes", "5", "--robots", "2"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=400,
        env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip
    assert out.returncode in (0, 1), out.stdout + out.stderr  # 1: a goal not met (timings are not judged here)
    text = out.stdout
    assert "in-process floor" in text and "full pipeline, 1 robot" in text and "full pipeline, farm of 2" in text
    assert "pipeline / floor:" in text and "farm / one robot:" in text
    assert text.strip().splitlines()[-1].startswith("goal (one robot >= 10,000 pushes/h")


def test_bench_plan_runs_every_executor_and_report_plans_draws_them(tmp_path, planner_artifact):
    out = _bench("plan", "--model", str(planner_artifact), "--scenarios", "translate_y", "--seeds", "1",
                 "--workers", "1", "--out", str(tmp_path))  # fmt: skip
    for label in ("greedy / directed", "mpc / random", "multi_step / steered", "open_loop / chained", "no reuse"):
        assert label in out, out
    assert "open vs closed loop" in out and "plan reuse" in out
    assert out.strip().splitlines()[-1].startswith("goal (multi-step MPC + chained >= 97 %")
    assert "NOT met (no obstacle scenario" in out.strip().splitlines()[-1]
    from services.planner.bench_output import read_results

    meta, results = read_results(tmp_path / "plan_runs.json")
    assert len(results) == 12 and meta["seeds"] == 1 and meta["scenarios"] == ["translate_y"]
    assert all(r.pushes == len(r.trajectory) - 1 or not r.reached for r in results)
    assert sum(r.reached for r in results if r.run.executor in ("mpc", "multi_step")) >= 8
    report = subprocess.run(
        [PYTHON, "-m", "services.cli", "report", "plans", "--runs", str(tmp_path / "plan_runs.json")],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert report.returncode == 0, report.stdout + report.stderr
    for name in ("trees_around_obstacle.png", "executions.png"):
        assert (tmp_path / "report" / name).stat().st_size > 10_000
    bad = subprocess.run(
        [PYTHON, "-m", "services.cli", "report", "plans", "--runs", str(tmp_path / "missing.json")],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "not a plan bench results file" in bad.stdout


def test_bench_soak_samples_every_service_and_ends_with_a_goal_line(tmp_path):
    """A short soak (the 10,000-push run is the command's default): every process of the lab is sampled, the
    curve and the figure are written, the last line is the verdict."""
    from services.service_processes import lab_file_text, sim_sections

    address = "127.0.0.65"
    sections = sim_sections(address, 0.0) + f'[services.robot]\narm_host = "{address}"\n[services.camera]\n'
    sections += "[services.recorder]\n[services.explorer]\nenabled = false\n"
    config = tmp_path / "lab.toml"
    config.write_text(lab_file_text(tmp_path, "soaktest", sections))
    out = tmp_path / "soak"
    run = subprocess.run(
        [PYTHON, "-m", "services.cli", "bench", "soak", "--pushes", "30", "--config", str(config), "--out", str(out),
         "--sample-period-s", "1"],
        cwd=REPO, capture_output=True, text=True, timeout=300, env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip
    text = run.stdout
    assert run.returncode in (0, 1), text + run.stderr
    for process in ("recorder", "sim", "robot", "camera", "explorer", "hub", "launcher"):
        assert f"│ {process:>8} │" in text, process
    assert "pushes: 3" in text and "restarts: none" in text
    assert (out / "soak.png").stat().st_size > 10_000
    lines = (out / "samples.csv").read_text().splitlines()
    assert len(lines) >= 7 and {line.split(",")[3] for line in lines} >= {"hub", "explorer", "sim"}
    last = text.strip().splitlines()[-1]
    assert last.startswith("goal (30 pushes;") and (": met (" in last) == (run.returncode == 0)
