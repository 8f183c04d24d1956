"""Each integration test file binds its simulated robots to loopback addresses of its own (the ur_rtde ports are
fixed, so two files on one address clash as soon as they run at once, e.g. under parallel workers)."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

INTEGRATION = Path(__file__).resolve().parents[1] / "integration"
ADDRESS = re.compile(r"127\.0\.0\.(\d{1,3})\b")


def test_no_two_integration_files_share_a_robot_address() -> None:
    users: dict[str, set[str]] = defaultdict(set)
    for path in INTEGRATION.glob("*.py"):
        for last in ADDRESS.findall(path.read_text()):
            if last != "1":  # 127.0.0.1: hubs and bridges on ports the tests choose free
                users[f"127.0.0.{last}"].add(path.name)
    assert users, "no robot address found: the scan is broken"
    shared = {address: sorted(files) for address, files in users.items() if len(files) > 1}
    assert not shared, f"loopback addresses used by more than one test file: {shared}"
