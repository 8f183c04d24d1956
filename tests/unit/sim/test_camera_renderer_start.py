"""The camera renderer's start-up, which the sim waits for before it serves RTDE: a failure is named, a start
that never comes is bounded."""

from __future__ import annotations

import mujoco
import pytest

from services.sim import camera_renderer
from services.sim.camera_renderer import CameraRenderer
from services.sim.config import SimConfig

EMPTY = mujoco.MjModel.from_xml_string("<mujoco/>")


def test_a_renderer_that_cannot_start_is_named(monkeypatch) -> None:
    def no_gl(*args: object) -> None:
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(camera_renderer.mujoco, "Renderer", no_gl)
    renderer = CameraRenderer(SimConfig(), EMPTY, lambda header, data: None)
    renderer.start()
    with pytest.raises(RuntimeError, match="the camera renderer failed to start: gladLoadGL error"):
        renderer.wait_set_up(10.0)


def test_a_start_that_does_not_come_is_bounded() -> None:
    renderer = CameraRenderer(SimConfig(), EMPTY, lambda header, data: None)  # never started
    with pytest.raises(RuntimeError, match=r"did not start within 0\.05 s"):
        renderer.wait_set_up(0.05)
