"""`python -m services.tools.bench NAME ...`: the same as `pushlab bench NAME ...`."""

import sys

from services.tools.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
