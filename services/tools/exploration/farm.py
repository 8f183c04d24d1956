"""The labs of an exploration run: one complete lab per robot (sim, robot, camera, explorer, recorder) derived
from one lab_config file, written as files the launcher and the services read. Robot i gets lab id
`<lab_id>-r<i>` (the plain lab id when there is one robot), the hub port + i, its sim on the farm's first
address + i, and its share of the pushes."""

from __future__ import annotations

import copy
import ipaddress
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from lab_config import LabConfig, load_lab_config


@dataclass(frozen=True)
class RobotLab:
    robot_id: str
    lab: LabConfig
    path: Path

    @property
    def quota(self) -> int:
        """The samples of this robot the dataset holds when its explorer is done (its `pushes_count`)."""
        return int(self.lab.services["explorer"].pushes_count)  # type: ignore[attr-defined]


#: what runs on a robot's own machine in a farm of hosts; the explorer and the recorder stay with the launcher
CELL_SERVICES = ("sim", "robot", "camera")


def _cell_host(lab: LabConfig, index: int, robots: int) -> str | None:
    """Robot i's machine: the i-th `[hosts]` block of the lab file (file order), None when it has none."""
    if not lab.hosts:
        return None
    names = list(lab.hosts)
    if robots > len(names):
        raise ValueError(
            f"{lab.source}: {robots} robots but {len(names)} [hosts] ({', '.join(names)}): one host per robot's cell"
        )
    return names[index]


def shares(total: int, robots: int) -> list[int]:
    """`total` pushes split over `robots` as evenly as whole pushes allow (the first ones take the rest)."""
    base, rest = divmod(total, robots)
    return [base + (1 if i < rest else 0) for i in range(robots)]


def _with_port_offset(endpoint: str, offset: int) -> str:
    head, port = endpoint.rsplit(":", 1)
    return f"{head}:{int(port) + offset}"


def robot_raw_config(
    raw: dict[str, Any],
    lab: LabConfig,
    index: int,
    robots: int,
    *,
    dataset_dir: Path,
    pushes: int,
    protocol: int | None,
    real_time_factor: float | None,
    seed: int,
    runs_dir: Path | None = None,
) -> dict[str, Any]:
    out = copy.deepcopy(raw)
    robot_id = f"r{index}"
    address = str(ipaddress.IPv4Address(lab.farm.first_robot_address) + index)
    out["lab"]["lab_id"] = lab.lab.lab_id if robots == 1 else f"{lab.lab.lab_id}-{robot_id}"
    if runs_dir is not None:
        out["lab"]["runs_dir"] = str(runs_dir)
    out.setdefault("bus", {})["hub_endpoint"] = _with_port_offset(lab.bus.hub_endpoint, index)
    cell_host = _cell_host(lab, index, robots)
    if cell_host is not None:  # every robot's hub takes its own host on its own port
        remote = lab.bus.remote_listen_endpoint
        if remote is None:
            raise ValueError(f"{lab.source}: a farm of hosts needs [bus].remote_listen_endpoint (the hosts' way in)")
        out["bus"]["remote_listen_endpoint"] = _with_port_offset(remote, index)
        block = dict(raw["hosts"][cell_host])
        block["hub_endpoint"] = _with_port_offset(lab.hosts[cell_host].hub_endpoint, index)
        out["hosts"] = {cell_host: block}
    elif index:  # one remote endpoint per machine: robot 0's hub offers it
        out["bus"].pop("remote_listen_endpoint", None)
    services = out.setdefault("services", {})
    for name in ("sim", "robot", "camera"):
        if name not in services or not services[name].get("enabled", True):
            raise ValueError(f"{lab.source}: exploring needs [services.{name}] enabled")
    for name, block in services.items():
        placed = block.get("host")
        if placed is not None and placed != lab.launcher.host_name and name not in CELL_SERVICES:
            raise ValueError(
                f"{lab.source}: services.{name}.host: a farm of hosts places each robot's cell (sim, robot, camera) "
                f"on its host; {name} stays with the launcher"
            )
        if name in CELL_SERVICES:
            block.pop("host", None)
            if cell_host is not None:
                block["host"] = cell_host
    services["sim"].setdefault("rtde", {})["host"] = address
    services["robot"]["arm_host"] = address
    if real_time_factor is not None:
        services["sim"]["real_time_factor_ratio"] = real_time_factor
    # no periodic frames: the pushes trigger five a push (snapshots, localisation), live enough for a monitor, and
    # a periodic frame would be rendered and detected while the arm moves, on the sim's critical path
    services["sim"].setdefault("camera", {})["frame_rate_hz"] = 0.0
    explorer = services.setdefault("explorer", {})
    explorer.update(
        enabled=True, dataset_dir=str(dataset_dir), robot_id=robot_id, pushes_count=pushes, seed=seed + index
    )
    if protocol is not None:
        explorer["protocol"] = protocol
    learner = services.get("learner", {})
    if learner.get("enabled") and "online" in learner:
        if index == 0:  # the learner learns from what this exploration writes: one learner for the farm
            learner["online"]["dataset_dir"] = str(dataset_dir)
        else:  # robot i > 0 would train the same versions again on the same cores; its explorer uses coverage
            learner["enabled"] = False
    return out


def write_robot_labs(
    lab: LabConfig,
    folder: Path,
    pushes_per_robot: list[int],
    *,
    dataset_dir: Path,
    protocol: int | None = None,
    real_time_factor: float | None = None,
    seed: int = 1,
    runs_dir: Path | None = None,
) -> list[RobotLab]:
    """Write one lab_config per robot into `folder` and load each back (a bad derivation fails here, named)."""
    raw = tomllib.loads(Path(lab.source).read_text())
    folder.mkdir(parents=True, exist_ok=True)
    labs = []
    robots = len(pushes_per_robot)
    for i, pushes in enumerate(pushes_per_robot):
        derived = robot_raw_config(
            raw,
            lab,
            i,
            robots,
            dataset_dir=dataset_dir.resolve(),
            pushes=pushes,
            protocol=protocol,
            real_time_factor=real_time_factor,
            seed=seed,
            runs_dir=runs_dir,
        )
        path = folder / f"lab-r{i}.toml"
        path.write_text(tomli_w.dumps(derived))
        labs.append(RobotLab(f"r{i}", load_lab_config(path), path))
    return labs


@dataclass(frozen=True)
class HostJoin:
    """What to run on a robot's machine in a farm of hosts: its agent, with the robot's lab file and its bundle."""

    robot_id: str
    host: str
    lab_file: Path
    credentials: Path

    def command(self) -> str:
        return f"pushlab host join --config {self.lab_file} --host {self.host} --credentials {self.credentials}"


def export_host_joins(labs: list[RobotLab]) -> list[HostJoin]:
    """Each robot lab's host bundle (`pushlab keys --export host:NAME`), beside its lab file; none without hosts."""
    from services.runtime import lab_secrets

    joins = []
    for robot in labs:
        for host in robot.lab.hosts:
            bundle = robot.path.with_name(f"{robot.path.stem}-{host}.json")
            lab_secrets.write_private(bundle, lab_secrets.host_credentials(robot.lab, host).to_json())
            joins.append(HostJoin(robot.robot_id, host, robot.path.resolve(), bundle.resolve()))
    return joins
