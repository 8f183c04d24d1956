"""OMPL 1.7.0 crashes at interpreter exit when a second libompl is loaded; through `services.planner.ompl_bindings`
a process that plans exits 0, and a failing process still exits 1 (the fix neither hides nor invents failures)."""

from __future__ import annotations

import subprocess
import sys

from tests.helpers import REPO

PLAN = """
import numpy as np
from lab_config import load_lab_config
from services.planner.config import PlannerConfig
from services.planner.planning_cell import PlanningCell
from services.planner.planner_model import push_model
from services.planner.push_planner import PushPlanner
lab = load_lab_config()
cfg = lab.services["planner"]
planner = PushPlanner(push_model(lab, __import__("pathlib").Path({artifact!r})), PlanningCell.for_lab(lab, cfg), cfg)
path = planner.plan((-0.1, 0.0, 0.0), (0.05, 0.0, 0.0), "directed", time_limit_s=120.0)  # a bound: first exact
assert path.exact
{tail}
"""


def _run(artifact, tail: str) -> subprocess.CompletedProcess:
    code = PLAN.format(artifact=str(artifact), tail=tail)
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)


def test_a_process_that_planned_exits_cleanly(planner_artifact):
    done = _run(planner_artifact, "print('planned', len(path.controls))")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "planned" in done.stdout


def test_a_failing_process_that_planned_still_fails(planner_artifact):
    done = _run(planner_artifact, "raise SystemExit(1)")
    assert done.returncode == 1, done.stderr[-2000:]
