"""`python -m services.recorder --config FILE`: record the lab's bus into the session MCAP."""

import sys

from services.recorder.node import run
from services.recorder.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("recorder", run, WIRING, description=__doc__ or ""))
