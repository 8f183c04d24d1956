"""ArmConnection over the unmodified ur_rtde client: RTDEControlInterface, RTDEReceiveInterface and the
dashboard. Only this module imports ur_rtde. Pointing `host` at a real UR is the only change for hardware."""

from __future__ import annotations

import logging
import threading
import time

import dashboard_client
import rtde_control
import rtde_receive

from services.robot.arm_connection import ArmReading

log = logging.getLogger("pushlab.robot.arm")
#: ur_rtde's own limit for the uploaded script to start (RTDEControlInterface: 5 s)
SCRIPT_START_TIMEOUT_S = 5.0
#: a controller streams at 125 or 500 Hz: a timestamp unchanged this long means the stream is dead
STREAM_STALL_S = 1.0
#: `watch` waits this long at most for the stream's next state package (2.5 periods of a CB3's 125 Hz) ...
WATCH_WAIT_S = 0.02
#: ... looking every millisecond (the C++ getters cost microseconds; no reply crosses the worker's pipe)
WATCH_LOOK_S = 0.001


#: kicks closer together than this are not sent (every request from the robot kicks; a push's watch loop asks
#: at the stream's rate, and 50 Hz is 10 kicks per period of a 5 Hz watchdog)
MIN_KICK_GAP_S = 0.02


class UrRtdeArm:
    def __init__(
        self, host: str, tcp_offset: list[float], frequency_hz: float = -1.0, watchdog_min_frequency_hz: float = 0.0
    ) -> None:
        """`watchdog_min_frequency_hz` > 0: the controller's RTDE watchdog is armed (ur_rtde setWatchdog, URScript
        rtde_set_watchdog(..., "stop")) with every control script this client starts, and `kick_watchdog` must then
        be called at least that often, or the controller stops the arm and the program."""
        self.host = host
        self.tcp_offset = tcp_offset
        self.frequency_hz = frequency_hz
        self.watchdog_min_frequency_hz = watchdog_min_frequency_hz
        self._last_kick_s = 0.0
        self.control: rtde_control.RTDEControlInterface | None = None
        self.receive: rtde_receive.RTDEReceiveInterface | None = None
        self._receive_lock = threading.Lock()
        self._last_stamp_s = -1.0
        self._watched_stamp_s = -1.0
        self._stamp_seen_at = time.monotonic()

    def connect(self) -> None:
        self.close()
        self._last_stamp_s, self._stamp_seen_at = -1.0, time.monotonic()
        try:
            self.receive = rtde_receive.RTDEReceiveInterface(self.host, self.frequency_hz)
            self.control = rtde_control.RTDEControlInterface(self.host, self.frequency_hz)
        except RuntimeError as exc:
            raise ConnectionError(f"cannot reach the UR controller at {self.host}: {exc}") from None
        self._set_up_program()

    def _set_up_program(self) -> None:
        """What each start of the control script needs again: the TCP offset and the watchdog (a UR removes a
        program's watchdogs when it stops)."""
        assert self.control is not None
        if not self.control.setTcp(self.tcp_offset):
            raise ConnectionError(f"the controller at {self.host} refused the TCP offset {self.tcp_offset}")
        if self.watchdog_min_frequency_hz > 0:
            if not self.control.setWatchdog(self.watchdog_min_frequency_hz):
                raise ConnectionError(f"the controller at {self.host} did not arm the RTDE watchdog")
            self.kick_watchdog(force=True)

    def kick_watchdog(self, force: bool = False) -> None:
        """Feed the controller's RTDE watchdog (ur_rtde kickWatchdog: one input package, no handshake)."""
        now = time.monotonic()
        control = self.control
        if self.watchdog_min_frequency_hz <= 0 or control is None:
            return
        if not force and now - self._last_kick_s < MIN_KICK_GAP_S:
            return
        if control.isConnected():
            control.kickWatchdog()
            self._last_kick_s = now

    def close(self) -> None:
        control, receive, self.control, self.receive = self.control, self.receive, None, None
        if control is not None:
            if control.isConnected():
                control.stopScript()
            control.disconnect()
        if receive is not None:
            receive.disconnect()

    def ensure_connected(self) -> None:
        if self.control is None or self.receive is None:
            self.connect()
            return
        with self._receive_lock:
            stalled_s = self._stalled_for_s(float(self.receive.getTimestamp()))
        if stalled_s is not None:
            # ur_rtde keeps saying "connected" when its receive thread died on a peer that vanished (a controller
            # restarted under it): the link is dead, so open both connections afresh
            log.warning("the RTDE stream from %s stalled %.1f s: reconnecting", self.host, stalled_s)
            self.connect()
            return
        with self._receive_lock:
            if not self.receive.isConnected():
                log.warning("RTDE receive connection lost: reconnecting")
                if not self.receive.reconnect():
                    raise ConnectionError(f"receive interface cannot reconnect to {self.host}")
        if not self.control.isConnected():
            log.warning("RTDE control connection lost: reconnecting")
            if not self.control.reconnect():
                raise ConnectionError(f"control interface cannot reconnect to {self.host}")
            self._set_up_program()
        if not self.control.isProgramRunning():
            log.warning("control script not running (a runtime error stops it): re-uploading it")
            self.control.reuploadScript()
            deadline = time.monotonic() + SCRIPT_START_TIMEOUT_S
            while not self.control.isProgramRunning():
                if time.monotonic() > deadline:
                    raise ConnectionError(f"the control script at {self.host} did not start again")
                time.sleep(0.01)
            self._set_up_program()

    def read(self) -> ArmReading:
        """The latest state; ConnectionError when the stream is gone or has stopped moving (its values would be
        stale: ur_rtde itself keeps returning the last ones)."""
        assert self.receive is not None, "connect() first"
        with self._receive_lock:
            r = self.receive
            if not r.isConnected():
                raise ConnectionError(f"the RTDE stream from {self.host} is closed")
            self._check_stream_moves(float(r.getTimestamp()))
            return ArmReading(
                joint_positions_rad=tuple(r.getActualQ()),
                joint_velocities_rad_s=tuple(r.getActualQd()),
                tcp_pose=tuple(r.getActualTCPPose()),
                robot_mode=int(r.getRobotMode()),
                safety_mode=int(r.getSafetyMode()),
                protective_stop=bool(r.isProtectiveStopped()),
                program_running=int(r.getRuntimeState()) == 2,
            )

    def _stalled_for_s(self, stamp_s: float) -> float | None:
        """How long the stream's timestamp has stood still, once that is over `STREAM_STALL_S`; else None."""
        now = time.monotonic()
        if stamp_s != self._last_stamp_s:
            self._last_stamp_s, self._stamp_seen_at = stamp_s, now
            return None
        still_s = now - self._stamp_seen_at
        return still_s if still_s > STREAM_STALL_S else None

    def _check_stream_moves(self, stamp_s: float) -> None:
        stalled_s = self._stalled_for_s(stamp_s)
        if stalled_s is not None:
            raise ConnectionError(f"the RTDE stream from {self.host} stalled ({stalled_s:.1f} s)")

    def move_l(self, pose: list[float], speed_m_s: float, accel_m_s2: float, asynchronous: bool = False) -> bool:
        assert self.control is not None
        return bool(self.control.moveL(pose, speed_m_s, accel_m_s2, asynchronous))

    def motion_done(self) -> bool:
        assert self.control is not None, "connect() first"
        if not self.control.isConnected():
            raise ConnectionError(f"the RTDE control connection to {self.host} is closed")
        return bool(self.control.getAsyncOperationProgress() < 0)

    def watch(self) -> tuple[ArmReading, bool]:
        """The next state package and whether the motion is done: returns as soon as a package newer than the
        last watch's arrives or the motion ends, else after `WATCH_WAIT_S`. A loop watching a motion thus runs at
        the stream's rate (the sim streams at once when the motion ends) without polling stale states."""
        assert self.receive is not None, "connect() first"
        deadline = time.monotonic() + WATCH_WAIT_S
        while True:
            done = self.motion_done()
            stamp_s = float(self.receive.getTimestamp())
            if done or stamp_s != self._watched_stamp_s or time.monotonic() >= deadline:
                self._watched_stamp_s = stamp_s
                return self.read(), done
            time.sleep(WATCH_LOOK_S)

    def ik_has_solution(self, pose: list[float]) -> bool:
        assert self.control is not None
        return bool(self.control.getInverseKinematicsHasSolution(pose))

    def stop(self, decel_m_s2: float) -> None:
        assert self.control is not None
        self.control.stopL(decel_m_s2)

    def unlock_protective_stop(self) -> bool:
        dash = dashboard_client.DashboardClient(self.host)
        try:
            dash.connect()
            dash.unlockProtectiveStop()
            return True
        except RuntimeError as exc:
            log.error("dashboard at %s: %s", self.host, exc)
            return False
        finally:
            dash.disconnect()
