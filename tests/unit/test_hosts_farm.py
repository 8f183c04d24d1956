"""A farm of hosts: robot i's cell (sim, robot, camera) goes to the lab file's i-th [hosts] block, on its own hub
port and remote port; other placements are refused; the bench's figures and projection from measured phases."""

from __future__ import annotations

import pytest

from lab_config import load_lab_config
from services.runtime.goal_line import Goal
from services.runtime.service_processes import lab_file_text
from services.tools.exploration.commands import HOSTS_LIMITS
from services.tools.exploration.farm import write_robot_labs
from services.tools.exploration.hosts_bench import HostsBench, Phase

HOSTS = """
[launcher]
host_name = "ops"
[hosts.cell0]
hub_endpoint = "tls/10.0.0.1:7448"
[hosts.cell1]
hub_endpoint = "tls/10.0.0.1:7448"
[services.recorder]
[services.sim]
[services.robot]
[services.camera]
[services.explorer]
"""


def _lab(tmp_path, explorer_host: str = ""):
    text = lab_file_text(tmp_path, "farm", HOSTS + explorer_host, hub_port=7447)
    text = text.replace("[bus]\n", '[bus]\nremote_listen_endpoint = "tls/10.0.0.1:7448"\n', 1)
    path = tmp_path / f"lab{len(explorer_host)}.toml"
    path.write_text(text)
    return load_lab_config(path)


def test_robot_i_cell_goes_to_host_i_on_its_own_ports(tmp_path):
    labs = write_robot_labs(_lab(tmp_path), tmp_path / "labs", [5, 5], dataset_dir=tmp_path / "d")
    for i, robot in enumerate(labs):
        lab = robot.lab
        assert list(lab.hosts) == [f"cell{i}"]
        assert lab.hosts[f"cell{i}"].hub_endpoint == f"tls/10.0.0.1:{7448 + i}"
        assert lab.bus.remote_listen_endpoint == f"tls/10.0.0.1:{7448 + i}"
        assert lab.bus.hub_endpoint.endswith(f":{7447 + i}")
        assert lab.services_on(f"cell{i}") == ["sim", "robot", "camera"]
        assert lab.services_on("ops") == ["recorder", "explorer"]


def test_more_robots_than_hosts_or_the_explorer_on_a_host_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"3 robots but 2 \[hosts\]"):
        write_robot_labs(_lab(tmp_path), tmp_path / "labs", [1, 1, 1], dataset_dir=tmp_path / "d")
    placed = _lab(tmp_path, 'host = "cell0"\n')  # after [services.explorer], the last block
    with pytest.raises(ValueError, match="explorer stays with the launcher"):
        write_robot_labs(placed, tmp_path / "l2", [1, 1], dataset_dir=tmp_path / "d")


def _phase(name, robots, cpu, steady, rate, duplicates=0, missing=0):
    return Phase(name=name, robots=robots, pushes=100, wall_s=30.0, cpu_s=cpu, hub_cpu_s=2.0, messages=6000,
                 rate_per_hour=rate, duplicates=duplicates, missing=missing, exit_codes={"explore": 0},
                 steady_cpu_per_push_s=steady)  # fmt: skip


def test_the_bench_judges_the_median_pair_and_projects_with_the_hub_machines_cost():
    one = _phase("one", 1, {"this machine": 50.0}, {"this machine": 0.45}, 11_000)
    pairs = [
        (_phase("core", 1, {"this machine": 60.0}, {"this machine": s}, 7_000),
         _phase("farm", 2, {"ops": 10.0}, {"ops": 0.05, "cell0": f / 2 - 0.025, "cell1": f / 2 - 0.025}, 13_000))
        for s, f in ((0.44, 0.47), (0.50, 0.60), (0.46, 0.49))
    ]  # fmt: skip
    bench = HostsBench(one, [], pairs, cores=2)
    goal = Goal(HOSTS_LIMITS)
    bench.judge(goal)
    assert goal.met, goal.line("t")
    assert "1.07x one robot on one core (median of 1.07, 1.20, 1.07)" in goal.line("t")
    rate, why = bench.projection(10)
    assert rate == min(10 * 11_000, 2 * 3600 / 0.05) == 110_000 and "144,000" in why
    bad = HostsBench(one, [], [(pairs[0][0], _phase("farm", 2, {}, {"ops": 1.0}, 1, duplicates=1))], cores=2)
    goal = Goal(HOSTS_LIMITS)
    bad.judge(goal)
    assert not goal.met and "1 duplicate or lost samples" in goal.line("t")
