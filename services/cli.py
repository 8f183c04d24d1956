"""The `pushlab` command: run lab sessions, review logs, monitor a lab, calibrate, benchmark. Its commands are
declared by the services themselves (`services/<name>/commands.py`, see `services.commands`)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rich.console import Console

from lab_config import LabConfigError
from protocols.bus import BusError
from services.commands import build_parser, discover, print_error
from services.lab_secrets import SecretsError


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser(discover(), __doc__ or "").parse_args(argv)
    console = Console()
    try:
        return int(args.handler(args, console))
    except LabConfigError as exc:
        print_error(console, str(exc))
        return 2
    except BusError as exc:
        hint = " (is another lab using this hub endpoint?)" if "in use" in str(exc) else ""
        print_error(console, f"{exc}{hint}")
        return 1
    except SecretsError as exc:
        print_error(console, str(exc))
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
