"""The session's combined log: one prefixed line per service line; a line that comes after the log closed (an
output pump still draining a child's last words) is dropped, never an exception in that pump's thread."""

from __future__ import annotations

import threading

from rich.console import Console

from services.launcher.lab_run import CombinedLog


def test_lines_are_prefixed_and_a_late_line_after_close_is_dropped(tmp_path):
    path = tmp_path / "logs" / "combined.log"
    with CombinedLog(path, Console(quiet=True), echo=False) as log:
        log.line("hub", "hub ready")
    log.line("hub", "a line after the session ended")  # no ValueError: I/O operation on closed file
    assert path.read_text() == f"{'hub':>12} | hub ready\n"


def test_lines_from_many_threads_each_land_whole(tmp_path):
    path = tmp_path / "combined.log"
    with CombinedLog(path, Console(quiet=True), echo=False) as log:
        threads = [
            threading.Thread(target=lambda n=n: [log.line(f"s{n}", f"line {i}") for i in range(200)]) for n in range(4)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=10)
    lines = path.read_text().splitlines()
    assert len(lines) == 800 and all(line.split(" | ")[1].startswith("line ") for line in lines)
