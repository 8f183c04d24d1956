"""`pushlab calibrate` against the sim: the chessboard views give back the true lens, which the camera reports
only as factory intrinsics (centred principal point, no distortion)."""

from __future__ import annotations

import subprocess

import pytest

from services.camera import calibration
from tests.helpers import PYTHON, REPO
from tests.sim_process import running_sim

ADDRESS = "127.0.0.26"


def test_calibration_recovers_the_true_lens(tmp_path):
    out = tmp_path / "camera.json"
    with running_sim(tmp_path, ADDRESS, real_time_factor=3.0) as sim:
        run = subprocess.run(
            [
                PYTHON,
                "-m",
                "services.tools.cli",
                "calibrate",
                "--config",
                sim.lab.source,
                "--views",
                "15",
                "--out",
                str(out),
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=180,
        )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "calibrated from" in run.stdout
    intr = calibration.load(out)
    # the sim's true lens (services/sim/config.py CameraSensorConfig): f 600, principal point (324, 237), k1 0.06
    assert intr.fx_px == pytest.approx(600.0, abs=2.0) and intr.fy_px == pytest.approx(600.0, abs=2.0)
    assert intr.cx_px == pytest.approx(324.0, abs=1.5) and intr.cy_px == pytest.approx(237.0, abs=1.5)
    assert 0.03 < intr.distortion[0] < 0.09


def test_a_broken_calibration_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "camera.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not a camera calibration file"):
        calibration.load(bad)
