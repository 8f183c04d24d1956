"""The `pushlab` command's parts: every `services/<name>/commands.py` and `services/tools/<name>/commands.py`
declares its commands in `COMMANDS` (name, help, its arguments, its handler) and the CLI (`services.tools.cli`)
finds them, so adding a command or a benchmark touches one file.
Handlers import what they need when they run: building the parser imports no simulator, SDK or learner."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from rich.console import Console
from rich.markup import escape

#: groups of sub-commands (`pushlab logs info`, `pushlab bench sim`) and their help
GROUPS = {
    "logs": "review session MCAP files",
    "bench": "benchmarks that print figures next to a baseline of the same run, ending in a goal line",
    "report": "figures (PNG) and tables from recorded data",
    "host": "run part of a lab on another machine (its [hosts] block)",
}


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    run: Callable[[argparse.Namespace, Console], int]
    arguments: Callable[[argparse.ArgumentParser], None] = lambda parser: None
    group: str | None = None  # a key of GROUPS: the command is `pushlab <group> <name>`


def build_parser(commands: list[Command], description: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pushlab", description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    groups: dict[str, argparse._SubParsersAction] = {}
    for group, text in GROUPS.items():
        if any(c.group == group for c in commands):
            groups[group] = sub.add_parser(group, help=text).add_subparsers(dest=f"{group}_command", required=True)
    seen: set[tuple[str | None, str]] = set()
    for command in commands:
        if (command.group, command.name) in seen:
            raise RuntimeError(f"two commands are called {' '.join(filter(None, (command.group, command.name)))}")
        seen.add((command.group, command.name))
        target = groups[command.group] if command.group else sub
        p = target.add_parser(command.name, help=command.help, description=command.help)
        command.arguments(p)
        p.set_defaults(handler=command.run)
    return parser


NO_LIMIT = 10**9


def whole_number(minimum: int = 1, maximum: int = NO_LIMIT) -> Callable[[str], int]:
    """An argparse `type`: a whole number in [minimum, maximum], else a usage error (exit 2) saying so."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not minimum <= value <= maximum:
            allowed = f"{minimum} or more" if maximum == NO_LIMIT else f"{minimum} to {maximum}"
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {value})")
        return value

    return parse


def number(minimum: float, maximum: float, *, above_minimum: bool = False) -> Callable[[str], float]:
    """An argparse `type`: a finite number in [minimum, maximum] (or above minimum), never nan or inf."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        low_ok = value > minimum if above_minimum else value >= minimum
        if not (low_ok and value <= maximum):  # also refuses nan; inf is above any maximum
            low = f"more than {minimum:g}" if above_minimum else f"at least {minimum:g}"
            raise argparse.ArgumentTypeError(f"must be {low} and at most {maximum:g} (got {text})")
        return value

    return parse


#: an argparse `type` for a run length in seconds (up to a day)
duration_s = number(0, 86400, above_minimum=True)


def print_error(console: Console, text: str, label: str = "error") -> None:
    """One line `error: <text>`, the text printed as it is (never read as Rich markup)."""
    console.print(f"[bold red]{label}:[/] {escape(' '.join(str(text).split()))}", highlight=False, soft_wrap=True)


def print_note(console: Console, text: str, label: str = "note") -> None:
    console.print(f"[yellow]{label}:[/] {escape(str(text))}", highlight=False, soft_wrap=True)


def run_parsed(args: argparse.Namespace) -> int:
    """Run a parsed command's handler; what the user got wrong (a lab_config file, a hub in use, a secret) is one
    red line and an exit code, not a traceback."""
    from lab_config import LabConfigError
    from protocols.bus import BusError
    from services.runtime.lab_secrets import SecretsError

    console = Console()
    try:
        return int(args.handler(args, console))
    except (LabConfigError, SecretsError) as exc:
        print_error(console, str(exc))
        return 2
    except BusError as exc:
        hint = " (is another lab using this hub endpoint?)" if "in use" in str(exc) else ""
        print_error(console, f"{exc}{hint}")
        return 1
    except KeyboardInterrupt:
        return 130
