"""`python -m services.robot --config FILE`: the robot controller (ur_rtde) serving push requests."""

import sys

from services.robot.node import run
from services.robot.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("robot", run, WIRING, description=__doc__ or ""))
