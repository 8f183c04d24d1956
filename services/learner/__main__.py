"""`python -m services.learner --config FILE`: announce model artifacts and answer prediction queries."""

import sys

from services.learner.node import run
from services.learner.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("learner", run, WIRING, description=__doc__ or ""))
