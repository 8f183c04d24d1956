import re
import subprocess
import tomllib

import pytest

from lab_config import DEFAULT_CONFIG, LabConfigError, load_lab_config
from tests.helpers import PYTHON, REPO

UNIT_SUFFIXES = (
    "_s",
    "_m",
    "_rad",
    "_hz",
    "_bytes",
    "_kg",
    "_px",
    "_count",
    "_n",
    "_rad_s",
    "_m_s",
    "_ratio",
    "_levels",
)
#: numbers that are names, not quantities
IDENTIFIERS = ("seed", "_port", "_id", "protocol")  # protocol: a row of thesis table 3.1


def test_default_config_loads_with_the_recorder_enabled():
    lab = load_lab_config()
    assert lab.lab.lab_id == "demo"
    assert "recorder" in lab.enabled_services()


def _numbers(table, path=""):
    for key, value in table.items():
        where = f"{path}.{key}" if path else key
        if isinstance(value, dict):
            yield from _numbers(value, where)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            yield where


def test_every_number_in_the_default_config_has_a_unit_in_its_name():
    raw = tomllib.loads(DEFAULT_CONFIG.read_text())
    offenders = [w for w in _numbers(raw) if not w.endswith(UNIT_SUFFIXES + IDENTIFIERS)]
    assert not offenders, f"numbers without units in their names: {offenders}"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[lab\nlab_id='x'", r"not valid TOML"),
        ("[lab]\nlab_id = 'Bad Id'", r"lab\.lab_id: String should match pattern.*'Bad Id'"),
        (
            "[lab]\nlab_id='x'\n[launcher]\nstop_timeout_s = -1",
            r"launcher\.stop_timeout_s: Input should be greater than 0",
        ),
        ("[lab]\nlab_id='x'\n[launcher]\nstop_timeout = 1", r"launcher\.stop_timeout: unknown field"),
        (
            "[lab]\nlab_id='x'\n[services.recorder]\nflush_period_s = 'soon'",
            r"services\.recorder\.flush_period_s: Input should be a valid number.*'soon'",
        ),
        (
            "[lab]\nlab_id='x'\n[services.teleporter]\nenabled = true",
            r"services\.teleporter: unknown service",
        ),
        ("[lab]\nlab_id='x'\n[extras]\na = 1", r"unknown section \[extras\]"),
        ("[bus]\nhub_endpoint='tcp/127.0.0.1:1'", r"missing section \[lab\]"),
        (
            "[lab]\nlab_id='x'\n[bus]\nhub_endpoint='localhost'",
            r"bus\.hub_endpoint: 'localhost' is not an endpoint like tcp/127\.0\.0\.1:7447",
        ),
    ],
)
def test_broken_files_name_file_field_and_problem(tmp_path, text, expected):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(LabConfigError) as info:
        load_lab_config(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert re.search(expected, message), message


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(LabConfigError, match="no such lab_config file"):
        load_lab_config(tmp_path / "nope.toml")


def test_cli_reports_a_broken_file_without_a_traceback(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[lab]\nlab_id='x'\n[services.recorder]\nchunk_size_bytes = 'big'\n")
    for command in (["config", str(path)], ["up", str(path)]):
        out = subprocess.run(
            [PYTHON, "-m", "services.tools.cli", *command], cwd=REPO, capture_output=True, text=True, timeout=60
        )
        assert out.returncode == 2
        text = out.stdout + out.stderr
        assert "services.recorder.chunk_size_bytes" in text and "Traceback" not in text
