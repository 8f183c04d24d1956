"""Between localisations the camera's live pose stream runs at `live_rate_hz` at most: which frames to take."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class LiveRate:
    period_s: float
    taken: int = 0
    skipped: int = 0
    _last_s: float | None = None

    def take(self, now_s: float) -> bool:
        """True for a frame at least one period after the last taken (the first is always taken)."""
        if self._last_s is not None and now_s - self._last_s < self.period_s:
            self.skipped += 1
            return False
        self._last_s = now_s
        self.taken += 1
        return True

    def count_forced(self) -> None:
        """A frame taken regardless of the rate (while localising)."""
        self.taken += 1
