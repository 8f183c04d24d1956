"""Low-pass filtering of SE(2) estimates (thesis 4.2 step 3) and the 'settled' test. Pure."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass
class Se2LowPass:
    """new = weight * old + (1 - weight) * measurement (yaw blended on the circle)."""

    weight: float
    state: tuple[float, float, float] | None = None

    def update(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        if self.state is None:
            self.state = (x, y, wrap(yaw))
        else:
            ox, oy, oyaw = self.state
            w = self.weight
            self.state = (w * ox + (1 - w) * x, w * oy + (1 - w) * y, wrap(oyaw + (1 - w) * wrap(yaw - oyaw)))
        return self.state

    def reset(self) -> None:
        self.state = None


@dataclass
class SettleDetector:
    """Settled when the last `count` raw estimates all lie within the tolerances of their mean."""

    count: int
    position_tolerance_m: float
    yaw_tolerance_rad: float
    recent: deque[tuple[float, float, float]] = field(default_factory=deque)

    def add(self, x: float, y: float, yaw: float) -> bool:
        self.recent.append((x, y, yaw))
        while len(self.recent) > self.count:
            self.recent.popleft()
        return self.settled

    @property
    def settled(self) -> bool:
        if len(self.recent) < self.count:
            return False
        mx = sum(p[0] for p in self.recent) / len(self.recent)
        my = sum(p[1] for p in self.recent) / len(self.recent)
        yaw0 = self.recent[0][2]
        return all(
            math.hypot(x - mx, y - my) <= self.position_tolerance_m and abs(wrap(yaw - yaw0)) <= self.yaw_tolerance_rad
            for x, y, yaw in self.recent
        )

    def clear(self) -> None:
        self.recent.clear()
