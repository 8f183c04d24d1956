"""`python -m services.launcher [FILE]`: run a lab session (same as `pushlab up`)."""

import sys

from services.launcher.commands import COMMANDS
from services.runtime.commands import build_parser, run_parsed

if __name__ == "__main__":
    parser = build_parser([c for c in COMMANDS if c.name == "up"], __doc__ or "")
    sys.exit(run_parsed(parser.parse_args(["up", *sys.argv[1:]])))
