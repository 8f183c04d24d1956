"""`python -m services.sim --config FILE`: the simulated UR5 cell (MuJoCo, RTDE shim, camera)."""

import sys

from services.runtime.service_node import service_main
from services.sim.node import run
from services.sim.wiring import WIRING

if __name__ == "__main__":
    sys.exit(service_main("sim", run, WIRING, description=__doc__ or ""))
