"""`python -m services.camera --config FILE`: AprilTag localisation of the box, table frame."""

import sys

from services.camera.node import run
from services.camera.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("camera", run, WIRING, description=__doc__ or ""))
