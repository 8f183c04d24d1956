"""The labs of an exploration run: one per robot, each on its own address, hub port and lab id, sharing pushes."""

from __future__ import annotations

import pytest

from lab_config import load_lab_config
from protocols import push_dataset
from services.runtime.service_processes import lab_file_text
from services.tools.exploration.exploration_run import explorer_finished
from services.tools.exploration.farm import shares, write_robot_labs

SECTIONS = """
[farm]
first_robot_address = "127.0.0.40"
[services.recorder]
[services.sim]
[services.robot]
[services.camera]
"""


@pytest.mark.parametrize(("total", "robots", "expected"), [(10, 1, [10]), (10, 3, [4, 3, 3]), (1, 2, [1, 0])])
def test_shares(total, robots, expected):
    assert shares(total, robots) == expected


def test_each_robot_gets_its_own_lab(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "farmtest", SECTIONS, hub_port=17000))
    labs = write_robot_labs(load_lab_config(path), tmp_path / "labs", [3, 2], dataset_dir=tmp_path / "d", seed=5)
    assert [r.lab.lab.lab_id for r in labs] == ["farmtest-r0", "farmtest-r1"]
    assert [r.lab.bus.hub_endpoint for r in labs] == ["tcp/127.0.0.1:17000", "tcp/127.0.0.1:17001"]
    for i, r in enumerate(labs):
        sim, robot, explorer = (r.lab.services[n] for n in ("sim", "robot", "explorer"))
        assert sim.rtde.host == robot.arm_host == f"127.0.0.{40 + i}"  # type: ignore[attr-defined]
        assert explorer.enabled and explorer.robot_id == f"r{i}" and explorer.seed == 5 + i  # type: ignore[attr-defined]
        assert sim.camera.frame_rate_hz == 0.0  # type: ignore[attr-defined]
    assert [r.lab.services["explorer"].pushes_count for r in labs] == [3, 2]  # type: ignore[attr-defined]
    assert [r.quota for r in labs] == [3, 2]


def test_an_explorer_is_finished_when_its_quota_is_in_a_part_not_only_in_its_journal(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "farmtest", SECTIONS, hub_port=17000))
    (robot,) = write_robot_labs(load_lab_config(path), tmp_path / "labs", [2], dataset_dir=tmp_path / "d")
    journal = push_dataset.journal_file(tmp_path / "d", "r0")
    assert not explorer_finished(tmp_path / "d", robot, {"robot_r0": 1})
    journal.parent.mkdir(parents=True)
    journal.write_text('{"sample_id": "r0-000001"}\n')  # written, maybe not yet published
    assert not explorer_finished(tmp_path / "d", robot, {"robot_r0": 2})
    journal.write_text("")  # flushed into a part, which the explorer does after its last publish
    assert explorer_finished(tmp_path / "d", robot, {"robot_r0": 2})


def test_a_lab_without_a_robot_cannot_explore(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "farmtest", "[services.sim]\n[services.camera]\n"))
    with pytest.raises(ValueError, match=r"exploring needs \[services.robot\] enabled"):
        write_robot_labs(load_lab_config(path), tmp_path / "labs", [1], dataset_dir=tmp_path / "d")


def test_explore_refuses_to_continue_a_dataset_of_another_protocol(tmp_path, capsys):
    from protocols import push_dataset as ds
    from services.tools.cli import main

    ds.write_card(tmp_path / "d", ds.DatasetCard(name="d", protocol=1, object_variant="A", created_ns=0))
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "farmtest", SECTIONS))
    assert main(["explore", str(path), "--pushes", "5", "--out", str(tmp_path / "d"), "--protocol", "2"]) == 2
    assert "holds protocol 1 / object A samples" in capsys.readouterr().out


def test_report_on_a_folder_that_is_no_dataset_names_it(tmp_path, capsys):
    from services.tools.cli import main

    assert main(["report", "explore", str(tmp_path)]) == 2
    assert "card.json" in capsys.readouterr().out


def test_the_farm_rate_counts_only_while_every_robot_produces():
    from services.tools.exploration.exploration_run import _steady_window

    history = [  # (wall s, total, per robot); r1 starts late, r0 finishes first
        (0.0, 0, [0, 0]), (1.0, 2, [2, 0]), (2.0, 4, [3, 1]), (4.0, 10, [6, 4]), (5.0, 12, [7, 5]), (6.0, 14, [7, 7]),
    ]  # fmt: skip
    assert _steady_window(history) == {"steady_samples": 8, "steady_s": 3.0}  # 2.0 s -> 5.0 s, 4 -> 12
    one = [(0.0, 0, [0]), (1.0, 1, [1]), (3.0, 5, [5])]
    assert _steady_window(one) == {"steady_samples": 4, "steady_s": 2.0}
    assert _steady_window([]) == {"steady_samples": 0, "steady_s": 0.0}


@pytest.mark.parametrize("argument", [["--pushes", "nan"], ["--pushes", "0"], ["--real-time-factor", "inf"]])
def test_explore_refuses_bad_numbers(tmp_path, argument, capsys):
    from services.tools.cli import main

    args = ["explore", "--out", str(tmp_path / "d"), "--pushes", "5", *argument]
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2


def test_explore_names_a_corrupt_dataset_it_was_asked_to_continue(tmp_path, capsys):
    from services.tools.cli import main

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "card.json").write_text("{not json")
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "farmtest", SECTIONS))
    assert main(["explore", str(path), "--pushes", "5", "--out", str(tmp_path / "d")]) == 2
    assert "card.json" in capsys.readouterr().out


def test_robot_0s_learner_learns_online_from_the_dataset_the_farm_writes_and_no_other_robot_runs_one(tmp_path):
    path = tmp_path / "lab.toml"
    online = SECTIONS + '[services.learner]\nenabled = true\n[services.learner.online]\nmodel = "N1"\n'
    path.write_text(lab_file_text(tmp_path, "farmtest", online, hub_port=17000))
    labs = write_robot_labs(load_lab_config(path), tmp_path / "labs", [3, 2], dataset_dir=tmp_path / "d", seed=5)
    first, second = (r.lab.services["learner"] for r in labs)
    assert first.enabled and first.online.dataset_dir == str(tmp_path / "d")  # type: ignore[attr-defined]
    assert not second.enabled
