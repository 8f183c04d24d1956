"""`python -m services.launcher [FILE]`: run a lab session (same as `pushlab up`)."""

import sys

from services.cli import main

if __name__ == "__main__":
    sys.exit(main(["up", *sys.argv[1:]]))
