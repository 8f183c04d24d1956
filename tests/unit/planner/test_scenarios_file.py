"""The plan bench's scenarios: the default set holds at least eight with obstacles, of different kinds, and
`--scenarios-file` reads any set, naming what is wrong in a broken file."""

from __future__ import annotations

from pathlib import Path

import pytest

from lab_config import load_lab_config
from services.planner.config import PlannerConfig
from services.tools.plan_bench.bench_output import load_scenarios_file


def test_the_default_set_has_eight_obstacle_scenarios_of_the_kinds_the_issue_names() -> None:
    cfg = load_lab_config().services["planner"]
    assert isinstance(cfg, PlannerConfig)
    with_obstacles = [s for s in cfg.scenarios if s.has_obstacles]
    assert len(with_obstacles) >= 8
    assert {"narrow_gap", "turn_in_place", "edge", "park", "u_turn"} <= {s.kind for s in with_obstacles}


def test_a_scenarios_file_replaces_the_set(tmp_path: Path) -> None:
    path = tmp_path / "held_out.toml"
    path.write_text(
        """
[[scenarios]]
name = "long_wall"
kind = "obstacle"
start = [-0.2, 0.0, 0.0]
goal = [0.2, 0.0, 0.5]
[[scenarios.obstacles]]
vertices_m = [[-0.01, -0.1], [0.01, -0.1], [0.01, 0.2], [-0.01, 0.2]]

[[scenarios]]
name = "plain"
kind = "translation"
start = [0.0, 0.0, 0.0]
goal = [0.1, 0.0, 0.0]
"""
    )
    scenarios = load_scenarios_file(path)
    assert [s.name for s in scenarios] == ["long_wall", "plain"]
    assert scenarios[0].has_obstacles and scenarios[0].obstacles[0].vertices_m[2] == (0.01, 0.2)
    assert not scenarios[1].has_obstacles


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[scenarios]\n", "cannot read a scenarios file"),
        ("title = 'none here'\n", "no [[scenarios]] tables"),
        ("[[scenarios]]\nname = 'a'\nkind = 'spin'\nstart = [0, 0, 0]\ngoal = [0, 0, 1]\n", "scenarios[0].kind"),
        ("[[scenarios]]\nname = 'a'\nkind = 'rotation'\nstart = [0, 0]\ngoal = [0, 0, 1]\n", "scenarios[0].start"),
        (
            "[[scenarios]]\nname = 'a'\nkind = 'rotation'\nstart = [0, 0, 0]\ngoal = [0, 0, 1]\n" * 2,
            "scenario names must be unique",
        ),
    ],
)
def test_a_broken_scenarios_file_is_refused_naming_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        load_scenarios_file(path)
