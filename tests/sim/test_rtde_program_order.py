"""A program uploaded on the script port (30003) starts after the RTDE inputs its client sent before it (30004):
ur_rtde clears the command register, then uploads its control script, and the new script reads that register
first. Run against the real server threads and sockets, with a controller that records what it sees."""

from __future__ import annotations

import socket

from protocols import rtde_wire as wire
from services.sim.registers import RegisterStore
from services.sim.robot_state import RobotState
from services.sim.rtde_server import ControllerIdentity, RtdeServer
from services.sim.script_upload import ScriptProgram
from tests.helpers import free_port, wait_for

PROGRAMS = 60


class RecordingController:
    """Records the command register as each program is loaded."""

    def __init__(self) -> None:
        self.registers = RegisterStore()
        self.seen_at_load: list[int] = []

    def state(self) -> RobotState:
        raise NotImplementedError  # no client here asks for outputs

    def load_program(self, program: ScriptProgram) -> None:
        with self.registers.lock:
            self.seen_at_load.append(self.registers.input_int[0])

    def stop_program(self) -> None: ...

    def program_running(self) -> bool:
        return True

    def protective_stopped(self) -> bool:
        return False

    def unlock_protective_stop(self) -> None: ...


def _reply(sock: socket.socket) -> bytes:
    size, _ = wire.HEADER.unpack(sock.recv(wire.HEADER.size, socket.MSG_WAITALL))
    return sock.recv(size - wire.HEADER.size, socket.MSG_WAITALL)


def test_a_program_starts_after_the_inputs_sent_before_it():
    ports = (free_port(), free_port(), free_port())
    controller = RecordingController()
    server = RtdeServer("127.0.0.1", ports, ControllerIdentity((3, 15, 8, 106339)), controller)
    server.start()
    try:
        rtde = socket.create_connection(("127.0.0.1", ports[0]), timeout=5)
        rtde.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # as ur_rtde's client: no Nagle delay
        script = socket.create_connection(("127.0.0.1", ports[2]), timeout=5)
        rtde.sendall(wire.packet(wire.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_0"))
        recipe_id = _reply(rtde)[0]
        assert recipe_id == 1
        rtde.sendall(wire.packet(wire.CONTROL_PACKAGE_START))
        assert _reply(rtde) == b"\x01"
        recipe = wire.Recipe(recipe_id, ("input_int_register_0",), ("INT32",))
        for i in range(1, PROGRAMS + 1):
            rtde.sendall(wire.packet(wire.DATA_PACKAGE, recipe.pack([i])))  # the command register, then at once
            script.sendall(b"def rtde_control():\n  sync()\nend\n")  # a program that reads it
            wait_for(lambda i=i: len(controller.seen_at_load) == i, 5, f"program {i} to be loaded")
        assert controller.seen_at_load == list(range(1, PROGRAMS + 1))
        assert server.stats.programs_received == PROGRAMS
    finally:
        server.close()
