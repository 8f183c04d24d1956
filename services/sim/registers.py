"""The controller's RTDE registers, shared by every RTDE connection and the running control script."""

from __future__ import annotations

import threading
from collections.abc import Callable

from protocols.rtde_wire import REGISTER_COUNT
from services.sim.controller_io import ControllerIo


class RegisterStore:
    """Input registers (written by clients) and output registers (written by the script), one global set."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.input_int = [0] * REGISTER_COUNT
        self.input_double = [0.0] * REGISTER_COUNT
        self.input_bit = [False] * REGISTER_COUNT
        self.output_int = [0] * REGISTER_COUNT
        self.output_double = [0.0] * REGISTER_COUNT
        self.output_bit = [False] * REGISTER_COUNT
        #: for each input int register, the input double registers written by the last data package that wrote
        #: it: tells a command's arguments from stale values (a package carries only its recipe's fields)
        self.command_doubles: dict[int, frozenset[int]] = {}
        #: bumped when the script changes an output register: the RTDE streams send at once (a command's
        #: acknowledgement, a motion's end) instead of at their next period
        self.output_version = 0
        self.outputs_changed = threading.Condition()
        #: called when a client's data package wrote input registers (a command): the sim wakes its idle loop
        self.on_input: Callable[[], None] = lambda: None
        #: for each RTDE input field, when a data package last carried it (time.monotonic): what an armed
        #: rtde_set_watchdog looks at
        self.input_updated_s: dict[str, float] = {}
        #: input fields whose client went away (until a client claims them again): the sim-only
        #: stop-on-disconnect option looks for the program's command register among them
        self.released_inputs: set[str] = set()
        #: digital/analog outputs, speed slider and input bits as clients set them (RTDEIOInterface)
        self.io = ControllerIo()

    def note_outputs(self) -> None:
        with self.outputs_changed:
            self.output_version += 1
            self.outputs_changed.notify_all()

    def table(self, direction: str, kind: str) -> list:
        return getattr(self, f"{direction}_{kind}")
