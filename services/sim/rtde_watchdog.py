"""URScript's RTDE watchdog as a UR controller keeps it: `rtde_set_watchdog(variable_name, min_frequency, action)`
arms one on an RTDE input variable; every data package that carries that variable feeds it; an input update
missing for longer than 1 / min_frequency takes the action. Watchdogs belong to the program: a program stop
removes them (here: they live on the running ControlScript and go with it). Pure logic, no clocks of its own.

ur_rtde arms one with `setWatchdog(min_frequency)` (its control script's command 35:
`rtde_set_watchdog("input_int_register_0", min_frequency, "stop")`, register 24 with the upper range) and feeds it
with `kickWatchdog()` (a data package writing 0 to that register); each of its commands feeds it too, since every
command package carries the command register."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

#: URScript's actions; "pause" is not modelled (ur_rtde's script never asks for it; the sim refuses it)
WatchdogAction = Literal["ignore", "stop"]


@dataclass(frozen=True)
class RtdeWatchdog:
    variable: str  # an RTDE input field, e.g. "input_int_register_0"
    min_frequency_hz: float
    action: WatchdogAction
    armed_at_s: float  # time.monotonic() when the program armed it: the first update is due a period later

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_frequency_hz) and self.min_frequency_hz > 0):
            raise ValueError(f"rtde_set_watchdog: min_frequency must be finite and > 0 Hz, got {self.min_frequency_hz}")
        if self.action not in ("ignore", "stop"):
            raise ValueError(f"rtde_set_watchdog: action {self.action!r} is not modelled by the sim ('stop', 'ignore')")

    @property
    def period_s(self) -> float:
        return 1.0 / self.min_frequency_hz

    def silence_s(self, last_update_s: float | None, now_s: float) -> float:
        """How long the variable has gone without an update, counted from the arming at the earliest."""
        since = self.armed_at_s if last_update_s is None else max(last_update_s, self.armed_at_s)
        return now_s - since

    def violation(self, last_update_s: float | None, now_s: float) -> str | None:
        """Why it trips now (None while the variable is updated often enough)."""
        silent_s = self.silence_s(last_update_s, now_s)
        if silent_s <= self.period_s:
            return None
        return (
            f"{self.variable} not updated for {silent_s:.3f} s (rtde_set_watchdog at {self.min_frequency_hz:g} Hz: "
            f"one update each {self.period_s:.3f} s, action {self.action!r})"
        )
