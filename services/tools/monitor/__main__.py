"""`python -m services.tools.monitor [--connect ENDPOINT]`: the same as `pushlab monitor`."""

import sys

from services.tools.cli import main

if __name__ == "__main__":
    sys.exit(main(["monitor", *sys.argv[1:]]))
