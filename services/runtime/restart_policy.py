"""When to restart a service that died: doubling back-off, reset after a stable run, a limit per window."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from lab_config.launcher_block import LauncherConfig


@dataclass
class RestartPolicy:
    config: LauncherConfig
    _restarts: deque[float] = field(default_factory=deque)
    _next_delay_s: float = -1.0

    def __post_init__(self) -> None:
        self._next_delay_s = self.config.restart_backoff_initial_s

    def on_exit(self, now_s: float, ran_for_s: float) -> float | None:
        """A service exited; return the delay before restarting it, or None to give up."""
        if ran_for_s >= self.config.stable_after_s:
            self._next_delay_s = self.config.restart_backoff_initial_s
        while self._restarts and now_s - self._restarts[0] > self.config.restart_window_s:
            self._restarts.popleft()
        if len(self._restarts) >= self.config.restart_limit_count:
            return None
        self._restarts.append(now_s)
        delay = self._next_delay_s
        self._next_delay_s = min(max(delay * 2, 0.05), self.config.restart_backoff_max_s)
        return delay
