"""`pushlab bench bus` runs end to end with two processes and prints its comparison (figures not judged)."""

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
