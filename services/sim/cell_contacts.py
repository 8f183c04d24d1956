"""What touches what in the MuJoCo cell, from the contacts of its last step: arm parts against the world (a
protective stop each), the box against obstacles, the pusher against the box (and where), arm parts near the box,
the pusher tip's height. Read-only: nothing here moves the cell."""

from __future__ import annotations

import mujoco
import numpy as np


class CellContacts:
    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, arm_geoms: set[int], world_geoms: set[int],
        obstacle_geoms: np.ndarray,
    ) -> None:  # fmt: skip
        self.model, self.data = model, data
        self.arm_geoms = arm_geoms
        self.obstacle_geoms = obstacle_geoms
        self.pusher_geom = model.geom("pusher").id
        self.box_geom = model.geom("box_geom").id
        self.box_body = model.body("box").id
        self._is_arm = np.zeros(model.ngeom, dtype=bool)
        self._is_arm[list(arm_geoms)] = True
        self._is_world = np.zeros(model.ngeom, dtype=bool)
        self._is_world[list(world_geoms)] = True
        self._pusher_on_box: bool | None = None  # of the current step, once asked

    def new_state(self) -> None:
        """The cell stepped or was set: what was known of its contacts is stale."""
        self._pusher_on_box = None

    def arm_collisions(self) -> list[str]:
        """Names of 'arm part - world' pairs in contact (table, obstacles): a protective stop each."""
        d = self.data
        if d.ncon == 0:
            return []
        geoms = d.contact.geom  # (ncon, 2), vectorised: this runs every physics step
        touching = d.contact.dist < 0
        arm = self._is_arm[geoms]
        world = self._is_world[geoms]
        hit = touching & ((arm[:, 0] & world[:, 1]) | (arm[:, 1] & world[:, 0]))
        if not hit.any():
            return []
        m = self.model
        return [f"{m.geom(int(a)).name}-{m.geom(int(b)).name}" for a, b in geoms[hit]]

    def box_obstacle_contact(self) -> bool:
        """Whether the box touches an obstacle now (evaluation: a planned path that hit one)."""
        d = self.data
        if d.ncon == 0 or not len(self.obstacle_geoms):
            return False
        g = d.contact.geom
        box = (g == self.box_geom).any(axis=1)
        obstacle = np.isin(g, self.obstacle_geoms).any(axis=1)
        return bool((box & obstacle & (d.contact.dist < 0)).any())

    def pusher_tip_height_m(self) -> float:
        """Height of the pusher tip's centre above the table top."""
        return float(self.data.geom_xpos[self.pusher_geom, 2])  # the world origin is on the table top

    def pusher_box_contact(self) -> bool:
        """Whether the pusher touches the box now (computed once per physics step: the push tracker and the
        contact watcher both ask at each control tick)."""
        if self._pusher_on_box is None:
            self._pusher_on_box = self._pusher_touches_box()
        return self._pusher_on_box

    def _pusher_touches_box(self) -> bool:
        d = self.data
        if d.ncon == 0:
            return False
        g = d.contact.geom
        pair = ((g[:, 0] == self.pusher_geom) & (g[:, 1] == self.box_geom)) | (
            (g[:, 1] == self.pusher_geom) & (g[:, 0] == self.box_geom)
        )
        return bool((pair & (d.contact.dist < 0)).any())

    def arm_box_contacts(self, margin_m: float = 0.0) -> list[str]:
        """Arm parts other than the pusher stick within `margin_m` of the box (must never happen)."""
        m, d = self.model, self.data
        out = []
        for g in sorted(self.arm_geoms - {self.pusher_geom}):
            dist = mujoco.mj_geomDistance(m, d, g, self.box_geom, 0.05, None)
            if dist < margin_m:
                out.append(m.geom(g).name)
        return out

    def pusher_box_contact_point(self) -> tuple[float, float] | None:
        """Where the pusher touches the box, in the box frame (x, y), or None."""
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            if {int(c.geom1), int(c.geom2)} == {self.pusher_geom, self.box_geom}:
                rot = d.xmat[self.box_body].reshape(3, 3)
                local = rot.T @ (np.array(c.pos) - d.xpos[self.box_body])
                return float(local[0]), float(local[1])
        return None
