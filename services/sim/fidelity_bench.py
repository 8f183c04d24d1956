"""`pushlab bench fidelity`: is the simulated cell's pushing faithful? In-process pushes of the simulated arm
(no protocol) against the rigid quasi-static reference, over a sweep of the box's world yaw, and the spread of
repeated pushes with the process noise on."""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lab_config.cell import CellConfig
from protocols.se2 import SE2Pose
from services.runtime.goal_line import Goal
from services.sim.box_pushes import PushOutcome, SidePush, run_side_push
from services.sim.cell_errors import no_errors
from services.sim.config import ContactConfig, ProcessNoiseConfig, SimConfig
from services.sim.paper_repeats import PaperSpread, run_paper_repeats
from services.sim.physics import CellPhysics
from services.sim.quasi_static_reference import ReferencePush, corner_supports, simulate_push, uniform_supports
from services.sim.scripted_push import InProcessArm
from services.sim.table_materials import PAPER_PUSH_SPEED_M_S

BOX_AT_M = (0.0, -0.05)
SWEEP_PUSHES = {"centre": SidePush(0.0), "+5 cm": SidePush(0.05), "0.4 rad": SidePush(0.0, 0.4)}
REPEAT_PUSHES = {"centre": SidePush(0.0), "corner": SidePush(0.10)}  # corner: 10 cm off centre, 1.5 cm from it
#: a push that should not turn may turn this much (the limits themselves: FIDELITY_LIMITS, services.sim.commands)
YAW_SPREAD_MIN_RAD = math.radians(0.1)
NOISE_OFF = ProcessNoiseConfig(
    friction_field_enabled=False,
    push_friction_enabled=False,
    pusher_friction_enabled=False,
    support_pressure_enabled=False,
    tip_jitter_enabled=False,
)
REFERENCE_MODEL = {"corners": "four corners", "uniform": "uniform"}


@dataclass
class SweepResult:
    """One push over the yaw sweep, one support model."""

    model: str
    push: str
    yaws_rad: list[float] = field(default_factory=list)
    outcomes: list[PushOutcome] = field(default_factory=list)

    def rotations(self) -> np.ndarray:
        return np.array([o.rotation_rad for o in self.outcomes])

    def translations(self) -> np.ndarray:
        return np.array([o.translation_m for o in self.outcomes])

    def yaw_spread_rad(self) -> float:
        r = self.rotations()
        return float(np.max(np.abs(r - r.mean())))

    def yaw_spread_ok(self, ratio: float) -> bool:
        return self.yaw_spread_rad() <= max(ratio * abs(float(self.rotations().mean())), YAW_SPREAD_MIN_RAD)

    def matches(self, ref: ReferencePush, ratio: float) -> tuple[float, float, bool]:
        """Rotation error (rad) and translation error (m) of the sweep's mean against the reference, and whether
        both are within `ratio` of it (rotation: or 0.1 deg for a push that should not turn)."""
        rot_err = abs(float(self.rotations().mean()) - ref.rotation_rad)
        ref_t = np.array([ref.forward_m, ref.sideways_m])
        t_err = float(np.linalg.norm(self.translations().mean(axis=0) - ref_t))
        ok = rot_err <= max(ratio * abs(ref.rotation_rad), YAW_SPREAD_MIN_RAD) and t_err <= (
            ratio * float(np.linalg.norm(ref_t))
        )
        return rot_err, t_err, ok


@dataclass
class RepeatResult:
    push: str
    outcomes: list[PushOutcome]

    def rotation_std_rad(self) -> float:
        return float(np.std([o.rotation_rad for o in self.outcomes]))

    def translation_std_m(self) -> float:
        t = np.array([o.translation_m for o in self.outcomes])
        return float(np.sqrt(np.sum(np.var(t, axis=0))))


@dataclass
class StepRate:
    label: str
    steps: int = 0
    seconds: float = 0.0

    @property
    def per_s(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else 0.0


class _Cell:
    """One in-process cell and arm; counts physics steps and their wall time."""

    def __init__(self, cell: CellConfig, sim: SimConfig, assets: Path, rate: StepRate) -> None:
        self.physics = CellPhysics(cell, sim, no_errors(), assets)
        self.arm = InProcessArm.for_cell(self.physics)
        self.rate = rate

    def push(self, push: SidePush, yaw_rad: float) -> PushOutcome:
        return self.push_from(push, SE2Pose.of(*BOX_AT_M, yaw_rad))

    def push_from(self, push: SidePush, start: SE2Pose, **motion: float) -> PushOutcome:
        self.physics.reset_box(start)
        steps0, t0 = self.physics._steps, time.perf_counter()
        out = run_side_push(self.arm, push, **motion)
        self.rate.steps += self.physics._steps - steps0
        self.rate.seconds += time.perf_counter() - t0
        return out


def reference(cell: CellConfig, sim: SimConfig, push: SidePush, model: str) -> ReferencePush:
    b = cell.box
    support = corner_supports(b.length_m, b.width_m) if model == "corners" else uniform_supports(b.length_m, b.width_m)
    return simulate_push(
        b.length_m,
        b.width_m,
        support,
        cell.robot.pusher_radius_m,
        sim.contact.pusher_friction_ratio,
        push.offset_m,
        push.angle_rad,
        push.distance_m,
    )


def yaw_sweep(
    models: Iterable[str], yaws_rad: list[float], advance: Callable[[], None], rates: dict[str, StepRate]
) -> list[SweepResult]:
    results = []
    with tempfile.TemporaryDirectory(prefix="pushlab-fidelity-") as assets:
        for model in models:
            contact = ContactConfig.model_validate({"support_model": model})
            cell = _Cell(CellConfig(), SimConfig(contact=contact, noise=NOISE_OFF), Path(assets), rates[model])
            for name, push in SWEEP_PUSHES.items():
                res = SweepResult(model, name)
                for yaw in yaws_rad:
                    res.yaws_rad.append(yaw)
                    res.outcomes.append(cell.push(push, yaw))
                    advance()
                results.append(res)
    return results


def paper_spread(material: str, repeats: int, wear: bool, advance: Callable[[], None], rate: StepRate) -> PaperSpread:
    """Yu 2016's repeat protocol in one cell with the default process noise on the named table material."""
    noise = ProcessNoiseConfig.model_validate({"table_material": material, "friction_wear_enabled": wear})
    with tempfile.TemporaryDirectory(prefix="pushlab-fidelity-") as assets:
        cell = _Cell(CellConfig(), SimConfig(noise=noise), Path(assets), rate)

        def push(side: SidePush, start: SE2Pose) -> PushOutcome:
            return cell.push_from(side, start, speed_m_s=PAPER_PUSH_SPEED_M_S)

        spread = run_paper_repeats(push, cell.physics.cell, material, repeats, advance)
        spread.friction_factor_after = cell.physics.supports.noise.wear.factor() if wear else 1.0
    return spread


def repeat_spread(repeats: int, advance: Callable[[], None], rate: StepRate) -> list[RepeatResult]:
    """The same push from the same start `repeats` times in one cell with the default process noise."""
    out = []
    with tempfile.TemporaryDirectory(prefix="pushlab-fidelity-") as assets:
        cell = _Cell(CellConfig(), SimConfig(), Path(assets), rate)
        for name, push in REPEAT_PUSHES.items():
            outcomes = []
            for _ in range(repeats):
                outcomes.append(cell.push(push, 0.0))
                advance()
            out.append(RepeatResult(name, outcomes))
    return out


# --- the report ---------------------------------------------------------------------------------------------------
LITERATURE = (
    "Bauza & Rodriguez 2017: repeated pushes the sensors cannot tell apart end differently, with a spread that "
    "depends on contact point and push angle; sizes: ProcessNoiseConfig comments, the paper protocol below"
)


@dataclass(frozen=True)
class PaperProtocol:
    """What the bench's Yu 2016 part runs: how many repeats, on which material, with or without wear."""

    repeats: int
    material: str = "abs"
    wear: bool = False


def _paper_table(spread: PaperSpread, protocol: PaperProtocol) -> object:
    from rich.table import Table

    paper = spread.paper
    table = Table(
        title=f"Yu 2016 repeat protocol, {protocol.repeats} repeats: contact halfway centre-edge, along the normal, "
        f"20 mm/s, 15 cm travel; process noise on, table material {protocol.material}"
        + (f", wear on (friction now {spread.friction_factor_after:.1%} of new)" if protocol.wear else "")
    )
    for col in ("", "mean move mm", "mean turn deg", "move std", "turn std"):
        table.add_column(col, justify="right")
    table.add_row(
        f"this cell (box {CellConfig().box.variant})",
        f"{spread.mean_translation_m() * 1000:.1f}",
        f"{math.degrees(spread.mean_rotation_rad()):.1f}",
        f"{spread.translation_std_m() * 1000:.2f} mm = {spread.translation_std_percent():.2f} %",
        f"{math.degrees(spread.rotation_std_rad()):.2f} deg = {spread.rotation_std_percent():.2f} %",
    )
    dx, dy, dth = paper.mean_mm_mm_deg
    table.add_row(
        f"Table IV, {protocol.material} (rect1)",
        f"{math.hypot(dx, dy):.1f}",
        f"{dth:.1f}",
        f"{paper.translation_std_mm:.1f} mm = {paper.translation_std_percent:.1f} %",
        f"{paper.rotation_std_deg:.1f} deg = {paper.rotation_std_percent:.1f} %",
    )
    return table


def run_fidelity_bench(
    yaw_step_deg: float, repeats: int, models: list[str], plot: Path, console: object, goal: Goal,
    protocol: PaperProtocol,
) -> int:  # fmt: skip
    """The bench; `goal` holds the limits `yaw_spread_ratio`, `reference_ratio` and `paper_ratio`
    (`pushlab bench fidelity`)."""
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from services.runtime.plots import yaw_sweep_plot

    assert isinstance(console, Console)
    yaws = [math.radians(v) for v in np.arange(0.0, 180.0 + 1e-9, yaw_step_deg)]
    cell, sim = CellConfig(), SimConfig()
    rates = {model: StepRate(f"{model}, noise off") for model in models}
    noisy = StepRate("corners, noise on")
    with Progress(console=console, transient=True) as progress:
        refs = {}
        task = progress.add_task("quasi-static reference", total=len(SWEEP_PUSHES) * 2 + len(REPEAT_PUSHES))
        for model in ("corners", "uniform"):
            for name, push in SWEEP_PUSHES.items():
                refs[(model, name)] = reference(cell, sim, push, model)
                progress.advance(task)
        for name, push in REPEAT_PUSHES.items():
            refs[("corners", name)] = reference(cell, sim, push, "corners")
            progress.advance(task)
        task = progress.add_task("yaw sweep", total=len(models) * len(SWEEP_PUSHES) * len(yaws))
        sweeps = yaw_sweep(models, yaws, lambda: progress.advance(task), rates)
        task = progress.add_task("repeats, noise on", total=repeats * len(REPEAT_PUSHES))
        spreads = repeat_spread(repeats, lambda: progress.advance(task), noisy)
        task = progress.add_task("Yu 2016 repeat protocol", total=protocol.repeats)
        paper = paper_spread(
            protocol.material, protocol.repeats, protocol.wear, lambda: progress.advance(task), StepRate("paper")
        )

    table = Table(
        title=f"yaw sweep 0-180 deg every {yaw_step_deg:g} deg ({len(yaws)} yaws), noise off; errors vs reference"
    )
    table.add_column("support, push", no_wrap=True)
    for col in ("rot deg", "spread deg", "fwd mm", "side mm", "slip mm", "d rot deg", "d trans mm"):
        table.add_column(col, justify="right")
    for s in sweeps:
        ref = refs[(s.model, s.push)]
        rot_err, t_err, ok = s.matches(ref, goal.limit("reference_ratio"))
        t = s.translations().mean(axis=0) * 1000
        spread_ok = s.yaw_spread_ok(goal.limit("yaw_spread_ratio"))
        series = f"{s.model}, {s.push}"
        goal.require(
            f"{series}: {goal.words('yaw_spread_ratio')}",
            spread_ok,
            f"{series} spread {math.degrees(s.yaw_spread_rad()):.3f} deg",
        )
        goal.require(
            f"{series}: {goal.words('reference_ratio')}",
            ok,
            f"{series} d rot {math.degrees(rot_err):.3f} deg, d trans {t_err * 1000:.2f} mm",
        )
        good, bad = ("green", "red")
        table.add_row(
            f"{s.model}, {s.push}",
            f"{math.degrees(s.rotations().mean()):.3f}",
            f"[{good if spread_ok else bad}]{math.degrees(s.yaw_spread_rad()):.3f}[/]",
            f"{t[0]:.2f}",
            f"{t[1]:.2f}",
            f"{np.mean([o.slip_m for o in s.outcomes]) * 1000:.2f}",
            f"[{good if ok else bad}]{math.degrees(rot_err):.3f}[/]",
            f"[{good if ok else bad}]{t_err * 1000:.2f}[/]",
        )
    console.print(table)
    ref_table = Table(title="quasi-static reference (rigid Coulomb, independent of the sim), both support models")
    ref_table.add_column("support, push", no_wrap=True)
    for col in ("rot deg", "fwd mm", "side mm", "slip mm", "sticking"):
        ref_table.add_column(col, justify="right")
    for model in ("corners", "uniform"):
        for name in SWEEP_PUSHES:
            r = refs[(model, name)]
            ref_table.add_row(
                f"{model}, {name}",
                f"{math.degrees(r.rotation_rad):.3f}",
                f"{r.forward_m * 1000:.2f}",
                f"{r.sideways_m * 1000:.2f}",
                f"{r.slip_m * 1000:.2f}",
                f"{r.sticking_fraction:.0%}",
            )
    console.print(ref_table)

    rep = Table(title=f"{repeats} repeats of one push from one start, process noise on (default sizes)")
    for col in ("push", "rotation mean deg", "rotation std deg", "translation std mm"):
        rep.add_column(col, justify="right")
    for spread in spreads:
        rep.add_row(
            spread.push,
            f"{math.degrees(np.mean([o.rotation_rad for o in spread.outcomes])):.3f}",
            f"{math.degrees(spread.rotation_std_rad()):.3f}",
            f"{spread.translation_std_m() * 1000:.3f}",
        )
    console.print(rep)
    console.print(_paper_table(paper, protocol))
    console.print(f"[dim]literature: {LITERATURE}[/]")
    centre, corner = spreads
    goal.require(
        "repeat spread > 0 and larger at the corner",
        0 < centre.rotation_std_rad() < corner.rotation_std_rad(),
        f"rotation std centre {math.degrees(centre.rotation_std_rad()):.3f} deg, corner "
        f"{math.degrees(corner.rotation_std_rad()):.3f} deg",
    )
    base = rates.get("corners")
    speeds = ", ".join(f"{r.label} {r.per_s:,.0f}" for r in (*rates.values(), noisy))
    ratio = f" (noise on / off: {noisy.per_s / base.per_s:.2f}x)" if base is not None and base.per_s > 0 else ""
    console.print(f"physics steps per second, in-process arm + box: {speeds}{ratio}")
    figure = yaw_sweep_plot(
        {
            f"{s.model}: {s.push}": ([math.degrees(y) for y in s.yaws_rad], np.degrees(s.rotations()).tolist())
            for s in sweeps
        },
        {f"{s.model}: {s.push}": math.degrees(refs[(s.model, s.push)].rotation_rad) for s in sweeps},
        plot,
    )
    console.print(f"figure: {figure}")
    t_ratio, r_ratio = paper.ratios()
    band = goal.limit("paper_ratio")
    goal.require(
        goal.words("paper_ratio"),
        paper.within(band),
        f"Yu 2016 protocol on {protocol.material}: translation std {paper.translation_std_percent():.2f} % "
        f"({t_ratio:.2f}x Table IV's {paper.paper.translation_std_percent:.1f} %), rotation std "
        f"{paper.rotation_std_percent():.2f} % ({r_ratio:.2f}x its {paper.paper.rotation_std_percent:.1f} %), "
        f"band {1 / band:.2f}-{band:.2f}x",
    )
    console.print(goal.line(f"{goal.text()}; repeat spread > 0 and larger at the corner"), soft_wrap=True)
    return goal.exit_code
