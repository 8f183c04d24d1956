"""`python -m services.explorer --config FILE`: autonomous push exploration into a dataset."""

import sys

from services.explorer.node import run
from services.explorer.wiring import WIRING
from services.runtime.service_node import service_main

if __name__ == "__main__":
    sys.exit(service_main("explorer", run, WIRING, description=__doc__ or ""))
