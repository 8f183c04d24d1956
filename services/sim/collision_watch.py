"""Evaluation: collisions of any part with the world, checked at every physics step (a touch shorter than a
control period is not missed). Counted per kind as collisions: a contact that starts again within
`REJOIN_S` of its last touch (a box scraping along a wall chatters in and out of contact) is the same one.

| kind | what |
|---|---|
| box-obstacle | the box touches an obstacle |
| pusher-obstacle, arm-obstacle | the pusher tip, or another arm part, touches an obstacle |
| pusher-table, arm-table | the pusher tip, or another arm part, touches the table |
| box-table edge | a corner of the box's footprint leaves the table top |

Arm contacts with the world are what the sim's controller answers with a protective stop (`sim_runner.py`,
once per control period); this watch sees them at every step, for benches that judge a run by them."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from services.sim.physics import CellPhysics

#: a contact of the same kind resumed within this long after it ended belongs to the same collision
REJOIN_S = 0.1
KINDS = ("box-obstacle", "pusher-obstacle", "arm-obstacle", "pusher-table", "arm-table", "box-table edge")
ARM_WORLD_KINDS = frozenset({"pusher-obstacle", "arm-obstacle", "pusher-table", "arm-table"})
_EDGE = KINDS.index("box-table edge")


class CollisionWatch:
    """`step()` after every physics step; `counts` per kind; `started` the kinds that began at the last step."""

    def __init__(self, physics: CellPhysics) -> None:
        self.physics = physics
        m = physics.model
        table = m.geom("table").id
        c = physics.contacts
        obstacles = [int(g) for g in c.obstacle_geoms]
        arm = sorted(c.arm_geoms - {c.pusher_geom})
        pair_kind = np.full((m.ngeom, m.ngeom), -1, dtype=np.int8)

        def mark(a: list[int], b: list[int], kind: str) -> None:
            for i in a:
                for j in b:
                    pair_kind[i, j] = pair_kind[j, i] = KINDS.index(kind)

        mark([c.box_geom], obstacles, "box-obstacle")
        mark([c.pusher_geom], obstacles, "pusher-obstacle")
        mark(arm, obstacles, "arm-obstacle")
        mark([c.pusher_geom], [table], "pusher-table")
        mark(arm, [table], "arm-table")
        self._pair_kind = pair_kind
        cell = physics.cell
        self._half_table = (cell.table.length_m / 2, cell.table.width_m / 2)
        self._half_box = (cell.box.length_m / 2, cell.box.width_m / 2)
        self._half_diagonal = math.hypot(*self._half_box)
        self._box_qpos = [int(i) for i in physics.box_qpos]
        self._touching = 0  # a bit per kind
        self._rejoin_steps = max(1, round(REJOIN_S / physics.sim.physics_timestep_s))
        self._last_touch_step = [-(10**9)] * len(KINDS)
        self.counts: Counter[str] = Counter()
        self.started: tuple[str, ...] = ()
        self.steps_checked = 0

    def reset(self) -> None:
        """Forget what touches now (after the box was put somewhere else); the counts stay."""
        self._touching = 0
        self._last_touch_step = [-(10**9)] * len(KINDS)
        self.started = ()

    def step(self) -> tuple[str, ...]:
        """Check the physics as it is now; returns the kinds of contact that started at this step. Runs at every
        physics step, so the usual case (no pair of interest in contact, the box well inside the table) costs a
        lookup and a few scalar comparisons."""
        d = self.physics.data
        now = 0
        if d.ncon:
            g = d.contact.geom
            kinds = self._pair_kind[g[:, 0], g[:, 1]]
            if kinds.max() >= 0:
                for k in np.unique(kinds[(kinds >= 0) & (d.contact.dist < 0)]):
                    now |= 1 << int(k)
        if self._off_table(d.qpos):
            now |= 1 << _EDGE
        began = now & ~self._touching
        self._touching = now
        step = self.steps_checked
        self.steps_checked += 1
        started = []
        if now:
            for i in range(len(KINDS)):
                if now >> i & 1:
                    if began >> i & 1 and step - self._last_touch_step[i] > self._rejoin_steps:
                        started.append(KINDS[i])
                    self._last_touch_step[i] = step
        self.started = tuple(started)
        for kind in self.started:
            self.counts[kind] += 1
        return self.started

    def _off_table(self, qpos: np.ndarray) -> bool:
        """Whether a corner of the box's footprint is beyond the table top's edge."""
        ix, iy, iyaw = self._box_qpos
        x, y = float(qpos[ix]), float(qpos[iy])
        tx, ty = self._half_table
        r = self._half_diagonal
        if abs(x) + r <= tx and abs(y) + r <= ty:
            return False  # no corner can reach an edge
        yaw = float(qpos[iyaw])
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = self._half_box
        reach_x = abs(c) * hl + abs(s) * hw  # the footprint's half extent along the table's axes
        reach_y = abs(s) * hl + abs(c) * hw
        return abs(x) + reach_x > tx or abs(y) + reach_y > ty

    @property
    def total(self) -> int:
        return sum(self.counts.values())
