"""The fuzz bench's lab: the services it waits for and watches are every service its lab runs (a planner it did
not wait for answered none of its 80 malformed queries in a fresh-clone run: 320/400 refused)."""

from __future__ import annotations

from lab_config import load_lab_config
from protocols import topics
from services.tools.bench.fuzz_bench import SERVICES, lab_text


def test_the_bench_waits_for_and_watches_every_service_of_its_lab(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(lab_text(tmp_path))
    lab = load_lab_config(path)
    assert set(lab.enabled_services()) == set(SERVICES)
    assert len(topics.QUERIES) == 11  # the test of the small bench counts 40 x 11 refusals
