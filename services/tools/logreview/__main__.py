"""`python -m services.tools.logreview info|cat|replay FILE`: the same as `pushlab logs ...`."""

import sys

from services.tools.cli import main

if __name__ == "__main__":
    sys.exit(main(["logs", *sys.argv[1:]]))
