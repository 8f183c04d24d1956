"""The lab of `pushlab bench soak`, derived from a lab_config file: the cell's services and the explorer as
processes (recorder, sim, robot, camera, explorer; learner and planner off), the sim as fast as it can go with its
process noise on, the session log and the dataset in one folder."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from lab_config import LabConfig, load_lab_config

SOAK_SERVICES = ("recorder", "sim", "robot", "camera", "explorer")


def soak_raw_config(raw: dict[str, Any], out: Path, pushes: int) -> dict[str, Any]:
    lab = copy.deepcopy(raw)
    lab["lab"]["runs_dir"] = str(out.resolve())
    services = lab.setdefault("services", {})
    for name in SOAK_SERVICES[:-1]:
        if not services.get(name, {}).get("enabled", True):
            raise ValueError(f"the soak needs [services.{name}] enabled")
    sim = services.setdefault("sim", {})
    sim["real_time_factor_ratio"] = 0.0  # fast mode: the same physics, only sooner
    sim.setdefault("camera", {})["frame_rate_hz"] = 0.0  # frames when pushes and localisations ask for them
    services.setdefault("explorer", {}).update(
        enabled=True, dataset_dir=str((out / "dataset").resolve()), robot_id="r0", pushes_count=pushes
    )
    for name, block in services.items():
        if name not in SOAK_SERVICES:
            block["enabled"] = False
    return lab


def write_soak_lab(base: LabConfig, out: Path, pushes: int) -> LabConfig:
    """The soak's lab_config written into its folder and loaded back (a bad derivation fails here)."""
    raw = tomllib.loads(Path(base.source).read_text())
    out.mkdir(parents=True, exist_ok=True)
    path = out / "lab.toml"
    path.write_text(tomli_w.dumps(soak_raw_config(raw, out, pushes)))
    return load_lab_config(path)
