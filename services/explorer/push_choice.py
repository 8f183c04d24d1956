"""Choosing the next exploration push among candidates drawn from the protocol's distribution (thesis table 3.1;
the zones have already ruled on each): where each would leave the box, by the analytic quasi-static model
(`protocols/limit_surface.py` with nominal parameters: a push's direction and its turn, roughly, are all the
choice needs), and how scarce the start poses there are (`coverage.py`). The choice is soft: a candidate is
picked with a probability falling with its scarcity score (`temperature`: 0 picks the scarcest, large is the
random draw), so the pushes stay the protocol's, only their order of arrival at each part of the table changes.
Pure: candidates, a generator and the counts in; one candidate's index out."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lab_config.cell import CellConfig
from protocols.limit_surface import predict_transforms
from protocols.messages import PushSpec, SE2Pose
from protocols.push_geometry import Footprint, thesis_inputs
from protocols.se2 import compose_arrays
from services.explorer.config import ExplorerConfig
from services.explorer.coverage import Coverage
from services.explorer.push_sampler import ZonedPush, draw_push

#: c = m_max / f_max of a box on uniform support, as a fraction of its half diagonal (a uniform square's mean
#: distance from its centre is 0.54 of it); the explorer's guess before any model is fitted
NOMINAL_C_RATIO = 0.54
#: pusher-box friction for the guess: cardboard on a plastic pusher (the learner fits the real one)
NOMINAL_PUSHER_FRICTION = 0.3
STEPS = 20  # the guess needs no finer integration


def predicted_ends(start: SE2Pose, pushes: Sequence[PushSpec], footprint: Footprint) -> np.ndarray:
    """(n, 3) table poses the box would have after each push from `start`, by the nominal analytic model."""
    half_diag = float(np.hypot(footprint.length_m, footprint.width_m)) / 2
    moves = predict_transforms(
        thesis_inputs(pushes),
        footprint.length_m,
        footprint.width_m,
        NOMINAL_C_RATIO * half_diag,
        NOMINAL_PUSHER_FRICTION,
        STEPS,
    )
    return compose_arrays(np.tile(start.as_tuple(), (len(pushes), 1)), moves)


def choose(rng: np.random.Generator, scores: np.ndarray, temperature: float) -> int:
    """An index drawn with probability proportional to exp(-score / temperature); the lowest at 0."""
    if len(scores) == 0:
        raise ValueError("no candidate to choose from")
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"candidate scores must be finite, got {scores.tolist()}")
    if temperature <= 0:
        best = np.flatnonzero(scores == scores.min())
        return int(rng.choice(best))
    weights = np.exp(-(scores - scores.min()) / temperature)
    return int(rng.choice(len(scores), p=weights / weights.sum()))


def coverage_choice(
    rng: np.random.Generator,
    start: SE2Pose,
    pushes: Sequence[PushSpec],
    footprint: Footprint,
    coverage: Coverage,
    temperature: float,
    spreads: np.ndarray | None = None,
    uncertainty_weight: float = 0.0,
) -> int:
    """The index of the push to make: the one leaving the box where starts are scarcest, softly. With `spreads`
    (the model's predicted spread of each push, m), a push the model is less sure of scores lower by
    `uncertainty_weight` times its spread over the candidates' mean spread: where the model is unsure comes first,
    coverage still weighs."""
    ends = predicted_ends(start, pushes, footprint)
    scores = coverage.scarcities(ends)
    if spreads is not None:
        if spreads.shape != (len(pushes),) or not np.all(np.isfinite(spreads)) or np.any(spreads < 0):
            raise ValueError(f"spreads must be {len(pushes)} finite values >= 0, got {spreads.tolist()}")
        mean = float(spreads.mean())
        if mean > 0:
            scores = scores - uncertainty_weight * spreads / mean
    return choose(rng, scores, temperature)


def coverage_of(cfg: ExplorerConfig, cell: CellConfig) -> Coverage:
    """An empty count on the explorer's grid, for the cell's zones and box."""
    period = cell.box.yaw_period_rad
    return Coverage(
        cell_m=cfg.coverage_cell_m,
        inner_radius_m=cell.zones.inner_radius_m,
        yaw_period_rad=period,
        yaw_bins=round(np.degrees(period) / cfg.coverage_yaw_bin_deg),
    )


def draw_candidates(
    rng: np.random.Generator, cfg: ExplorerConfig, cell: CellConfig, pose: SE2Pose
) -> list[ZonedPush] | None:
    """The draws the strategy chooses among (one for random), each ruled on by the zone; None in the emergency
    zone. `NoAcceptablePush` as `draw_push`."""
    counts = {"random": 1, "coverage": cfg.candidates_count, "uncertainty": cfg.uncertainty_candidates_count}
    draws = counts[cfg.strategy]
    drawn: list[ZonedPush] = []
    for _ in range(draws):
        zoned = draw_push(rng, cell.box.footprint, cfg.protocol, cell.zones, pose, cfg.max_rejections_count)
        if zoned is None:
            return None
        drawn.append(zoned)
    return drawn


def pick(
    rng: np.random.Generator,
    cfg: ExplorerConfig,
    cell: CellConfig,
    pose: SE2Pose,
    drawn: list[ZonedPush],
    coverage: Coverage,
    spreads: np.ndarray | None = None,
) -> ZonedPush:
    """The candidate to push (`coverage_choice`, with the model's spreads when the strategy has them), counting
    the refused draws of all of them."""
    if len(drawn) == 1:
        return drawn[0]
    pushes = [z.push for z in drawn]
    i = coverage_choice(rng, pose, pushes, cell.box.footprint, coverage, cfg.choice_temperature, spreads,
                        cfg.uncertainty_weight)  # fmt: skip
    return ZonedPush(drawn[i].push, drawn[i].zone, sum(z.rejections for z in drawn))


def next_push(
    rng: np.random.Generator, cfg: ExplorerConfig, cell: CellConfig, pose: SE2Pose, coverage: Coverage
) -> ZonedPush | None:
    """The explorer's next push for a box at `pose` without a model: random, the protocol's draw as thesis table
    3.1 has it; otherwise `candidates_count` (`uncertainty_candidates_count`) draws and `pick` by coverage. None in
    the emergency zone."""
    drawn = draw_candidates(rng, cfg, cell, pose)
    return None if drawn is None else pick(rng, cfg, cell, pose, drawn, coverage)
