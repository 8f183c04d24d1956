"""`python -m services.planner --config FILE`: plan pushes and execute them closed loop over the bus."""

import sys

from services.planner.node import run
from services.planner.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("planner", run, WIRING, description=__doc__ or ""))
