"""The `pushlab` command: run lab sessions, review logs, monitor a lab, calibrate, benchmark. Its commands are
declared by the services themselves (`services/<name>/commands.py`, see `services.runtime.commands`)."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from collections.abc import Sequence

import services
import services.tools
from services.runtime.commands import Command, build_parser, run_parsed


def discover() -> list[Command]:
    """Every command declared by a `services.<package>.commands` module, in package order."""
    found: list[Command] = []
    packages = [
        f"{parent.__name__}.{info.name}"
        for parent in (services, services.tools)
        for info in sorted(pkgutil.iter_modules(parent.__path__), key=lambda i: i.name)
        if info.ispkg
    ]
    for package in packages:
        name = f"{package}.commands"
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        found.extend(getattr(module, "COMMANDS", ()))
    return found


def main(argv: Sequence[str] | None = None) -> int:
    return run_parsed(build_parser(discover(), __doc__ or "").parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
