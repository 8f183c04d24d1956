"""How every `pushlab bench ...` judges: a goal is a list of named conditions, each a measured figure held against
a limit (or a plain yes/no the bench establishes); the goal line names every condition that failed with its
figure, and the command exits 1 on NOT met, 0 on met. A condition that could not be measured fails, so a bench
that measured nothing never reads met.

Limits have keys, and `--goal KEY=VALUE` on any bench replaces one for that run (a stricter target, or one set to
fail on purpose, as the tests do to check the exit code)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Limit:
    """A figure of merit's bound: `text` says it in words with `{limit}` where the number goes."""

    key: str
    text: str
    limit: float
    at_most: bool = True  # the figure must be <= limit; False: >= limit

    def holds(self, figure: float, limit: float) -> bool:
        return figure <= limit if self.at_most else figure >= limit  # nan compares False: never passes

    def words(self, limit: float) -> str:
        return self.text.format(limit=f"{limit:g}")


@dataclass(frozen=True)
class Condition:
    name: str  # what was judged, in words
    met: bool
    shown: str  # the figure as measured, e.g. "1.31x"


@dataclass
class Goal:
    """The conditions of one bench run, judged as the figures come in. `limits` are the bench's defaults;
    `overrides` (from `--goal`) replace some for this run."""

    limits: Sequence[Limit]
    overrides: Mapping[str, float] = field(default_factory=dict)
    conditions: list[Condition] = field(default_factory=list)

    def __post_init__(self) -> None:
        known = {limit.key for limit in self.limits}
        unknown = sorted(set(self.overrides) - known)
        if unknown:
            raise ValueError(f"unknown goal key(s) {unknown}; this bench has {sorted(known)}")

    def limit(self, key: str) -> float:
        return float(self.overrides.get(key, self._limit(key).limit))

    def _limit(self, key: str) -> Limit:
        for limit in self.limits:
            if limit.key == key:
                return limit
        raise KeyError(f"no goal limit {key!r}")

    def words(self, key: str) -> str:
        """The limit `key` in words, with this run's bound."""
        return self._limit(key).words(self.limit(key))

    def text(self) -> str:
        """The goal in words, with the limits of this run."""
        return "; ".join(limit.words(self.limit(limit.key)) for limit in self.limits)

    def judge(self, key: str, figure: float | None, shown: str, label: str = "") -> bool:
        """Hold `figure` against the limit `key`; None (not measured) fails."""
        limit = self._limit(key)
        bound = self.limit(key)
        ok = figure is not None and limit.holds(float(figure), bound)
        name = f"{label}: " if label else ""
        if figure is None:
            name += f"{limit.words(bound)} (not measured)"
        else:
            name += limit.words(bound)
        self.conditions.append(Condition(name, ok, shown))
        return ok

    def require(self, name: str, ok: bool, shown: str) -> bool:
        """A yes/no condition that has no adjustable limit (e.g. 'the arm kept', 'every push answered')."""
        self.conditions.append(Condition(name, bool(ok), shown))
        return bool(ok)

    @property
    def met(self) -> bool:
        return bool(self.conditions) and all(c.met for c in self.conditions)

    @property
    def exit_code(self) -> int:
        return 0 if self.met else 1

    def line(self, title: str, detail: str = "") -> str:
        """`goal (<title>): met (<figures>)` or `goal (<title>): NOT met: <failed> (<the rest>)`."""
        tail = f"; {detail}" if detail else ""
        if not self.conditions:
            return f"goal ({title}): NOT met: nothing was judged{tail}"
        failed = [c for c in self.conditions if not c.met]
        passed = [c for c in self.conditions if c.met]
        ok_text = ", ".join(c.shown for c in passed)
        if not failed:
            return f"goal ({title}): met ({ok_text}{tail})"
        bad = "; ".join(f"{c.name}: {c.shown}" for c in failed)
        rest = f"ok: {ok_text}" if ok_text else ""
        return f"goal ({title}): NOT met: {bad} ({rest}{tail})" if rest or tail else f"goal ({title}): NOT met: {bad}"


def goal_argument(parser: argparse.ArgumentParser, limits: Sequence[Limit]) -> None:
    """`--goal KEY=VALUE` (repeatable) for a bench with these limits."""
    keys = {limit.key: limit for limit in limits}

    def parse(text: str) -> tuple[str, float]:
        key, sep, value = text.partition("=")
        if not sep or key not in keys:
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE with KEY one of {sorted(keys)} (got {text!r})")
        try:
            number = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise argparse.ArgumentTypeError(f"{key}: the limit must be a finite number (got {value})")
        return key, number

    listed = ", ".join(f"{limit.key} (default {limit.limit:g})" for limit in limits)
    parser.add_argument(
        "--goal",
        action="append",
        type=parse,
        default=[],
        metavar="KEY=VALUE",
        help=f"replace a goal limit for this run: {listed}",
    )


def goal_of(args: argparse.Namespace, limits: Sequence[Limit]) -> Goal:
    """The goal of a bench run: its limits with the command line's `--goal` overrides."""
    return Goal(limits, dict(getattr(args, "goal", None) or ()))
