"""`python -m services.host_agent host join ...`: the same as `pushlab host join ...`, without the rest of the CLI."""

import sys

from services.host_agent.commands import COMMANDS
from services.runtime.commands import build_parser, run_parsed

if __name__ == "__main__":
    sys.exit(run_parsed(build_parser(list(COMMANDS), __doc__ or "").parse_args()))
