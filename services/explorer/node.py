"""Explorer bus wiring: the exploration link over the bus (camera, robot, sim queries; frames in; samples out),
the dataset writer, and the loop that runs until this robot's pushes are done or the service is stopped."""

from __future__ import annotations

import importlib.metadata
import logging
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np

from protocols import push_dataset, topics
from protocols.bus import Bus, BusError
from protocols.messages import (
    CameraFrameHeader,
    LearningProgress,
    LocalizeRequest,
    ObjectPose,
    ParkRequest,
    PredictRequest,
    PushRequest,
    PushResult,
    PushSample,
    ResetObjectRequest,
    SE2Pose,
    now_ns,
)
from protocols.model_uncertainty import se2_spreads
from protocols.se2 import THESIS_ROTATION_WEIGHT_M_PER_RAD
from services.explorer.config import ExplorerConfig
from services.explorer.exploration import PushExplorer
from services.runtime.link_error import LinkError
from services.runtime.service_node import ServiceNode

log = logging.getLogger("pushlab.explorer")
FRAME_WAIT_S = 1.0
FRAMES_KEPT = 32
CURVE_KEPT = 12  # learning progress points the stop's line shows
SUFFIX = {"jpeg": "jpg", "png": "png"}
T = TypeVar("T")


class BusLink:
    """The lab as the explorer reaches it: queries with timeouts, the newest frames kept by seq."""

    def __init__(self, bus: Bus, park_timeout_s: float) -> None:
        self.bus = bus
        self.park_timeout_s = park_timeout_s
        self._frames: OrderedDict[int, tuple[CameraFrameHeader, bytes]] = OrderedDict()
        self._arrived = threading.Condition()
        bus.subscribe_frames(topics.CAMERA_FRAME, self._on_frame)
        self._samples = bus.publisher(topics.PUSH_SAMPLE)
        #: the learner's online versions as they come (the newest few); `learned`: the first that said stop
        self.curve: deque[LearningProgress] = deque(maxlen=CURVE_KEPT)
        self.learned: LearningProgress | None = None
        bus.subscribe(topics.LEARNER_PROGRESS, self._on_progress)

    def _on_progress(self, progress: LearningProgress, key: str) -> None:
        self.curve.append(progress)
        if progress.learning_stopped and self.learned is None:
            self.learned = progress

    def _on_frame(self, header: CameraFrameHeader, data: bytes, key: str) -> None:
        with self._arrived:
            self._frames[header.seq] = (header, data)
            while len(self._frames) > FRAMES_KEPT:
                self._frames.popitem(last=False)
            self._arrived.notify_all()

    def _query(self, what: str, call: Callable[[], T]) -> T:
        try:
            return call()
        except BusError as exc:
            raise LinkError(f"{what}: {exc}") from None

    def localize(self, timeout_s: float) -> ObjectPose:
        request = LocalizeRequest(settle_timeout_s=timeout_s)
        return self._query("localize", lambda: self.bus.query(topics.LOCALIZE, request, timeout_s=timeout_s + 2.0))

    def execute(self, request: PushRequest, timeout_s: float) -> PushResult:
        return self._query("push", lambda: self.bus.query(topics.EXECUTE_PUSH, request, timeout_s=timeout_s))

    def reset_box(self, reason: str) -> None:
        self._query(
            "reset", lambda: self.bus.query(topics.RESET_OBJECT, ResetObjectRequest(reason=reason), timeout_s=10.0)
        )

    def park(self, reason: str) -> bool:
        try:
            return self.bus.query(topics.PARK_ARM, ParkRequest(reason=reason), timeout_s=self.park_timeout_s).ok
        except BusError as exc:
            log.warning("park: %s", exc)
            return False

    def predict_spreads(self, pushes: np.ndarray, box_pose: SE2Pose, timeout_s: float) -> np.ndarray:
        request = PredictRequest(
            pushes=tuple(tuple(float(v) for v in row) for row in pushes),  # type: ignore[misc]
            with_covariance=True,
            box_poses=(box_pose.as_tuple(),) * len(pushes),
        )
        reply = self._query("predict", lambda: self.bus.query(topics.PREDICT, request, timeout_s=timeout_s))
        cov = np.array(reply.covariances, dtype=float).reshape(-1, 3, 3)
        if len(cov) != len(pushes):
            raise LinkError(f"predict: {reply.model_id} gave {len(cov)} covariances for {len(pushes)} pushes")
        return se2_spreads(cov, THESIS_ROTATION_WEIGHT_M_PER_RAD)

    def fetch_frame(self, seq: int, after_ns: int) -> tuple[bytes, str] | None:
        return self._wait_for(lambda h: h.seq == seq and h.stamp_ns >= after_ns)

    def frame_at(self, stamp_ns: int) -> tuple[bytes, str] | None:
        return self._wait_for(lambda h: h.stamp_ns == stamp_ns)

    def _wait_for(self, wanted: Callable[[CameraFrameHeader], bool]) -> tuple[bytes, str] | None:
        deadline = time.monotonic() + FRAME_WAIT_S
        with self._arrived:
            while True:
                frame = next((f for f in reversed(self._frames.values()) if wanted(f[0])), None)
                if frame is not None:
                    break
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._arrived.wait(left)
        header, data = frame
        suffix = SUFFIX.get(header.encoding)
        if suffix is not None:
            return data, suffix
        from protocols.frame_pixels import frame_pixels  # raw pixels: store a PNG

        ok, png = cv2.imencode(".png", cv2.cvtColor(frame_pixels(header, data), cv2.COLOR_RGB2BGR))
        return (np.asarray(png).tobytes(), "png") if ok else None

    def publish(self, sample: PushSample) -> None:
        try:
            self._samples.put(sample)
        except BusError as exc:
            raise LinkError(f"publish: {exc}") from None


def open_dataset(config: ExplorerConfig, node: ServiceNode) -> push_dataset.DatasetWriter:
    """The dataset folder with its card (created if new, checked if it exists) and this robot's writer."""
    folder = Path(config.dataset_dir)
    cell = node.lab.cell
    if (folder / push_dataset.CARD_FILE).exists():
        card = push_dataset.read_card(folder)
        if (card.protocol, card.object_variant) != (config.protocol, cell.box.variant):
            raise ValueError(
                f"{folder}: holds protocol {card.protocol} / object {card.object_variant}; this explorer collects "
                f"protocol {config.protocol} / object {cell.box.variant}: use another dataset_dir"
            )
    else:
        push_dataset.write_card(
            folder,
            push_dataset.DatasetCard(
                name=folder.name,
                protocol=config.protocol,
                object_variant=cell.box.variant,
                created_ns=now_ns(),
                config={
                    "software_version": importlib.metadata.version("pushlab"),
                    "lab_id": node.lab.lab.lab_id,
                    "explorer": config.model_dump(mode="json"),
                    "box": cell.box.model_dump(mode="json"),
                    "zones": cell.zones.model_dump(mode="json"),
                },
            ),
        )
    return push_dataset.DatasetWriter(folder, config.robot_id, config.part_size_count)


def republish_last_sample(mine: list[PushSample], link: BusLink) -> None:
    """This robot's newest written sample once more: a kill between writing a sample and publishing it would
    otherwise leave it out of the session log (the log's readers take the last copy of an id)."""
    last = max(mine, key=lambda s: s.sample_id, default=None)
    if last is not None:
        try:
            link.publish(last)
        except LinkError as exc:
            log.warning("could not publish %s again: %s", last.sample_id, exc)


def stopped_by_learning(written: int, curve: list[LearningProgress]) -> str:
    """The exploration_done line of a stop by the learner's stopping rule, with the curve that made it."""
    last = curve[-1] if curve else None
    points = ", ".join(f"{p.pushes_seen}: {p.validation_se2_m * 1000:.1f}" for p in curve)
    why = (
        f"{last.stale_count} versions without beating the announced one by more than "
        f"{last.validation_noise_m * 1000:.2f} mm (one standard error)"
        if last
        else "the learner said so"
    )
    return f"learning stopped at {written} samples: {why}; validation error (mm) by pushes: {points}"


def run(node: ServiceNode) -> None:
    config = node.config
    assert isinstance(config, ExplorerConfig)
    link = BusLink(node.bus, park_timeout_s=config.push_timeout_s + 10.0)
    writer = open_dataset(config, node)
    # an earlier exploration's early end does not end this one: it goes on until its own rule or quota
    push_dataset.stop_note_file(writer.folder, config.robot_id).unlink(missing_ok=True)

    def on_event(level: str, event: str, message: str) -> None:
        node.event("warning" if level == "warning" else "info", event, message)

    mine = (
        [s for s in push_dataset.read_samples(writer.folder) if s.robot == config.robot_id] if writer.sample_ids else []
    )
    starts = [s.start_pose for s in mine]
    explorer = PushExplorer(config, node.lab.cell, link, writer, node.session.session_id, on_event, starts)
    node.ready(f"{explorer.written}/{config.pushes_count} samples in {config.dataset_dir}")
    parts = 0
    try:
        republish_last_sample(mine, link)
        if not explorer.done:
            link.park("explorer starting: wait for any push of a previous explorer, then clear the view")

        def learned() -> bool:
            return config.stop_when_learned and link.learned is not None

        while not node.stop.is_set() and not explorer.done and not learned():
            try:
                explorer.step()
            except (LinkError, ValueError) as exc:
                node.set_health("degraded", str(exc)[:300])
                node.event("warning", "exploration_paused", str(exc)[:300])
                explorer.last_pose = None
                if not node.stop.wait(config.recover_period_s):
                    link.park(f"recovering: {exc}"[:200])  # waits for a robot that came back, clears the view
                continue
            fallbacks = sum(explorer.fallbacks.values())
            chosen = f", {fallbacks} chosen by coverage (no model in time)" if fallbacks else ""
            node.set_health("ok", f"{explorer.written}/{config.pushes_count} samples, {explorer.failed_pushes} failed"
                            f"{chosen}")  # fmt: skip
            if writer.parts_written != parts:  # a new part: the card's counts follow
                parts = writer.parts_written
                push_dataset.refresh_card_counts(writer.folder)
        if learned() and not explorer.done:
            writer.flush_part()
            push_dataset.refresh_card_counts(writer.folder)
            why = stopped_by_learning(explorer.written, list(link.curve))
            push_dataset.write_stop_note(writer.folder, config.robot_id, why)  # `pushlab explore` ends on it
            node.event("info", "exploration_done", why[:500])
            node.set_health("ok", f"done: the learning curve stopped it at {explorer.written} samples")
            node.stop.wait()
        elif explorer.done:
            writer.flush_part()
            push_dataset.refresh_card_counts(writer.folder)
            node.event("info", "exploration_done", f"{explorer.written} samples in {config.dataset_dir}")
            node.set_health("ok", f"done: {explorer.written}/{config.pushes_count} samples")
            node.stop.wait()
    finally:
        writer.close()
