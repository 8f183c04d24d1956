"""Every `pushlab bench ...` end to end in a small version: it prints its comparison and ends with one goal line
that names what failed, and it exits 1 when that line says NOT met. Timings are not judged here: a bench whose
verdict is a timing runs with `--goal` set so that it cannot be met, and the test checks the exit code and that
the line names that condition (the figures themselves are the benches' business, not the tests')."""

import os
import re
import subprocess

import numpy as np

from tests.helpers import PYTHON, REPO


def _bench(*args: str, expect: int, timeout_s: float = 300) -> str:
    out = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "bench", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, "COLUMNS": "200"},  # rich tables unwrapped
    )
    assert out.returncode == expect, out.stdout[-4000:] + out.stderr[-4000:]
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("goal ("), f"{last}\n(stderr:)\n{out.stderr[-4000:]}"  # a traceback ends with the code too
    assert (": met (" in last) == (expect == 0) and (": NOT met" in last) == (expect == 1), last
    return out.stdout


def _last(text: str) -> str:
    return text.strip().splitlines()[-1]


def test_bench_bus_prints_both_modes_and_the_ratio_and_fails_an_impossible_goal():
    text = _bench("bus", "--count", "50", "--throughput-count", "300", "--goal", "p50_us=1", expect=1)
    assert "raw zenoh" in text and "typed bus" in text
    assert "p50 typed/raw" in text and "typed/raw throughput" in text
    # 50 round trips: the ratio may fail too, so the 1 us condition is looked for among the failed ones
    failed = _last(text).split(": NOT met: ", 1)[1].split(" (ok: ", 1)[0]
    assert "0 B body: typed p50 <= 1 us: 0 B body" in failed and "1000 B body: typed p50 <= 1 us" in failed


def test_bench_sim_compares_ur_rtde_with_in_process_interleaved():
    text = _bench("sim", "--repeats", "2", "--goal", "ratio=0.01", expect=1)
    assert "in-process (no protocol)" in text and "through ur_rtde" in text and "ur_rtde / in-process:" in text
    assert "2/2 pairs" in text and "IQR" in text
    assert "NOT met: ur_rtde / in-process median cycle <= 0.01x" in _last(text)


def test_bench_localize_counts_every_pose_and_fails_an_impossible_rate(tmp_path):
    text = _bench("localize", "--poses", "3", "--frames-per-pose", "2", "--plot", str(tmp_path / "errors.png"),
                  "--goal", "rate_hz=100000", expect=1)  # fmt: skip
    assert (tmp_path / "errors.png").stat().st_size > 1000
    assert "calibration: fx" in text and "single tag PnP" in text and "bundle + calibration" in text
    assert "pupil" in text and "opencv_refined" in text and "/3" in text  # settled of the poses tried
    # 3 poses of 2-4 frames: some never settle, and count as failures (the full bench: 60 poses, 3 frames)
    assert ": NOT met: " in _last(text) and "pupil detection >= 100000 Hz: pupil" in _last(text)


def test_bench_push_judges_every_push_asked_for():
    text = _bench("push", "--pushes", "2", "--goal", "approach_max_mm=0.001", expect=1)  # a micrometre: not met
    assert "2 / 2" in text and "first contact vs approach point" in text
    last = _last(text)
    assert "NOT met: every first contact within 0.001 mm of its approach point: worst first contact" in last
    assert "(ok: 2/2 pushes ok and in contact, 0 transit contacts)" in last


def test_bench_fidelity_prints_the_sweep_the_reference_the_noise_spread_and_a_verdict(tmp_path):
    plot = str(tmp_path / "f.png")
    # a reference_ratio of 0 asks for no translation error at all: not met
    text = _bench("fidelity", "--yaw-step-deg", "90", "--repeats", "2", "--models", "corners", "--plot", plot,
                  "--paper-repeats", "2", "--material", "plywood", "--goal", "reference_ratio=0", expect=1)  # fmt: skip
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert "yaw sweep" in text and "quasi-static reference" in text and "repeats of one push" in text
    assert "Yu 2016 repeat protocol, 2 repeats" in text and "Table IV, plywood" in text
    assert "steps per second" in text
    last = _last(text)
    assert "NOT met: corners, centre: mean rotation and translation within 0 of the reference" in last
    assert "corners, centre spread" in last.split("(ok: ", 1)[1]  # the sweep's spread still met
    assert "Yu 2016 protocol on plywood: translation std" in last and "Table IV's 8.0 %" in last


def test_bench_fuzz_judges_every_input_and_keeps_a_running_lab_up():
    """The small version of `pushlab bench fuzz` (the full one: 10,000 per key, 100,000 RTDE packets); its goal on
    the arm-state stream's rate set to fail, every other condition met."""
    text = _bench("fuzz", "--per-key", "40", "--rtde-packets", "1500", "--dashboard-lines", "50",
                  "--goal", "arm_state_ratio=1000", expect=1)  # fmt: skip
    last = _last(text)  # one line, whatever width the tables above took
    assert "1,680/1,680 payloads kept as rejected" in last, last  # 40 x 42 stream keys
    assert "440/440 requests refused" in last, last  # 40 x 11 queryables (the learner's, the planner's, the hub clock)
    assert "push after: ok" in last, last
    assert "problem:" not in text, text[-6000:]
    failed = last.split(": NOT met: ", 1)[1].split(" (ok: ", 1)[0]
    assert failed.startswith("the robot's arm-state stream >= 1000x") and ";" not in failed, last  # that alone
    assert "0 of 1,500 RTDE packets not as a UR treats them" in last and "50/50 dashboard lines" in last


def test_bench_explore_prints_the_floor_one_robot_a_farm_and_a_verdict():
    text = _bench("explore", "--pushes", "10", "--farm-pushes", "10", "--floor-pushes", "5", "--robots", "2",
                  "--goal", "pushes_per_hour=1e9", expect=1, timeout_s=400)  # fmt: skip
    assert "in-process floor" in text and "full pipeline, 1 robot" in text and "full pipeline, farm of 2" in text
    assert "pipeline / floor:" in text and "farm / one robot:" in text
    assert _last(text).startswith("goal (one robot >= 1e+09 pushes/h") and "NOT met: one robot >= 1e+09" in _last(text)


def test_bench_hosts_runs_a_pair_on_namespace_hosts_and_judges_the_cpu_ratio():
    from services.tools.netns_hosts import unavailable
    from tests.helpers import needs

    needs(unavailable())
    text = _bench("hosts", "--pushes", "10", "--farm-pushes", "10", "--sizes", "none", "--repeats", "1",
                  "--goal", "cpu_ratio=0.01", expect=1, timeout_s=400)  # fmt: skip
    assert "one robot, this machine, on one core" in text and "farm of 2 hosts, a core per cell" in text
    assert "10 machines:" in text and "Assumes:" in text
    failed = _last(text).split(": NOT met: ", 1)[1]
    assert failed.startswith("a farm of 2 hosts, a core per cell, <= 0.01x") and "0 duplicate or lost" in failed


#: half of the lab_config's translate_y (20 cm): every executor, half the pushes (each a render and a detection)
SHORT_SCENARIO = """[[scenarios]]
name = "short_y"
kind = "translation"
start = [0.0, -0.04, 0.0]
goal = [0.0, 0.06, 0.0]
"""


def test_bench_plan_runs_every_executor_and_report_plans_draws_them(tmp_path, planner_artifact):
    scenarios = tmp_path / "scenarios.toml"
    scenarios.write_text(SHORT_SCENARIO)
    out = _bench("plan", "--model", str(planner_artifact), "--scenarios-file", str(scenarios), "--seeds", "1",
                 "--workers", "1", "--out", str(tmp_path), expect=1, timeout_s=600)  # fmt: skip
    for label in ("greedy / directed", "mpc / random", "multi_step / steered", "open_loop / chained", "no reuse"):
        assert label in out, out
    assert "open vs closed loop" in out and "plan reuse" in out and "cam %" in out
    assert _last(out).startswith("goal (multi-step MPC + chained >= 0.97 success by the true pose")
    assert "NOT met: obstacle scenarios run: no scenario with obstacles was run" in _last(out)
    from services.tools.plan_bench.bench_output import read_results

    meta, results = read_results(tmp_path / "plan_runs.json")
    assert len(results) == 12 and meta["seeds"] == 1 and meta["scenarios"] == ["short_y"]
    assert all(r.pushes == len(r.trajectory) - 1 or not r.camera_reached for r in results)
    assert all(r.reached == (r.true_error <= 0.05) for r in results)  # the verdict is the truth's
    assert all(len(r.plan_times_s) <= len(r.solve_times_s) for r in results)
    assert sum(r.reached for r in results if r.run.executor in ("mpc", "multi_step")) >= 8
    report = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "report", "plans", "--runs", str(tmp_path / "plan_runs.json")],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert report.returncode == 0, report.stdout + report.stderr
    for name in ("trees_short_y.png", "executions.png"):  # the trees of the scenario the bench ran
        assert (tmp_path / "report" / name).stat().st_size > 10_000
    bad = subprocess.run(
        [PYTHON, "-m", "services.tools.cli", "report", "plans", "--runs", str(tmp_path / "missing.json")],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "not a plan bench results file" in bad.stdout


def test_bench_soak_samples_every_service_and_ends_with_a_goal_line(tmp_path):
    """A short soak (the 10,000-push run is the command's default): every process of the lab is sampled, the
    curve and the figure are written, the last line is the verdict."""
    from services.runtime.service_processes import lab_file_text, sim_sections

    address = "127.0.0.65"
    sections = sim_sections(address, 0.0) + f'[services.robot]\narm_host = "{address}"\n[services.camera]\n'
    sections += "[services.recorder]\n[services.explorer]\nenabled = false\n"
    config = tmp_path / "lab.toml"
    config.write_text(lab_file_text(tmp_path, "soaktest", sections))
    out = tmp_path / "soak"
    text = _bench("soak", "--pushes", "15", "--config", str(config), "--out", str(out), "--sample-period-s", "1",
                  "--goal", "fd_growth=-1", expect=1)  # fmt: skip
    for process in ("recorder", "sim", "robot", "camera", "explorer", "hub", "launcher"):
        assert f"│ {process:>8} │" in text, process
    done = re.search(r"pushes: (\d+) in", text)
    assert done and int(done.group(1)) >= 15 and "restarts: none" in text, text[-3000:]
    assert (out / "soak.png").stat().st_size > 10_000
    lines = (out / "samples.csv").read_text().splitlines()
    assert len(lines) >= 7 and {line.split(",")[3] for line in lines} >= {"hub", "explorer", "sim"}
    last = _last(text)
    assert last.startswith("goal (15 pushes;") and "NOT met: file descriptors +-1 at most" in last


def _small_active_lab(tmp_path) -> str:  # type: ignore[no-untyped-def]
    """The embedded lab with a quick training protocol (2-member ensembles) and one short obstacle scenario."""
    import tomllib

    import tomli_w

    from lab_config import DEFAULT_CONFIG

    raw = tomllib.loads(DEFAULT_CONFIG.read_text())
    learner = raw["services"]["learner"]
    learner["protocol"].update(epochs_count=2, train_steps_count=40)
    learner["uncertainty"]["ensemble_members_count"] = 2
    raw["services"]["planner"]["max_pushes_count"] = 10  # a 30-push model may wander: the test times the parts only
    raw["services"]["planner"]["scenarios"] = [
        {"name": "beside_wall", "kind": "obstacle", "start": [-0.06, 0.0, 0.0], "goal": [0.03, 0.0, 0.0],
         "obstacles": [{"vertices_m": [[-0.15, 0.1], [0.15, 0.1], [0.15, 0.16], [-0.15, 0.16]], "height_m": 0.06}]}
    ]  # fmt: skip
    path = tmp_path / "lab.toml"
    path.write_text(tomli_w.dumps(raw))
    return str(path)


def test_bench_active_compares_strategies_on_one_held_out_set_and_plans_with_the_spread(tmp_path):
    """Both parts small: 30 pushes a strategy, versions at 15 and 30 with offline twins, a 10-push held-out set;
    the planning part on one short scenario beside a wall. One seed cannot meet the goal (3 are asked for)."""
    out = tmp_path / "active"
    text = _bench("active", "--config", _small_active_lab(tmp_path), "--pushes", "30", "--first", "15", "--every",
                  "15", "--seeds", "1", "--test-pushes", "10", "--plan-seeds", "1", "--workers", "2", "--out",
                  str(out), expect=1, timeout_s=600)  # fmt: skip
    assert "at least 3 seeds a strategy: 1 seeds" in _last(text)
    for shown in ("announced version's SE(2) error", "online vs offline on the same pushes", "random's final",
                  "learning_curves.png", "obstacle scenarios, multi-step MPC + chained", "spread-aware"):  # fmt: skip
        assert shown in text, text[-3000:]
    from services.tools.active_bench.active_bench import read_results

    meta, runs = read_results(out / "active.json")
    assert meta["checkpoints"] == [15, 30] and "partial" not in meta
    assert sorted((r.strategy, r.pushes) for r in runs) == [("random", 30), ("uncertainty", 30)]
    for r in runs:
        assert [p.pushes for p in r.points] == [15, 30] and r.points[0].accepted
        assert all(np.isfinite(p.announced_test_m) and p.announced_test_m > 0 for p in r.points)
        assert all(p.offline_test_m is not None for p in r.points if p.accepted)
    unsure = next(r for r in runs if r.strategy == "uncertainty")
    assert unsure.model_choices == 15  # every push after the first version asked its spreads
    assert (out / "learning_curves.png").stat().st_size > 10_000
    from services.tools.plan_bench.bench_output import read_results as read_plan_runs

    for side in ("fixed", "spread-aware"):  # each side's executions, for `pushlab report plans --runs`
        side_meta, executions = read_plan_runs(out / "planning" / side / "plan_runs.json")
        assert len(executions) == 1 and side_meta["spread_aware"] == (side == "spread-aware")
    again = _bench("active", "--from", str(out), "--no-planning", expect=1)  # saved runs judged again
    assert "at least 3 seeds a strategy: 1 seeds" in _last(again) and "spread-aware" not in _last(again)
    taken = subprocess.run([PYTHON, "-m", "services.tools.cli", "bench", "active", "--out", str(out)], cwd=REPO,
                           capture_output=True, text=True, timeout=120)  # fmt: skip
    assert taken.returncode == 2 and "holds a bench already" in taken.stdout
