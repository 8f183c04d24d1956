"""The exploration loop of thesis 4.1.2, one push at a time: localise P (or reuse the last P'), draw a push for
the zone the box is in, push (snapshots at Start and at contact), snapshot after, localise P', write the sample.
The lab is reached through an `ExplorationLink` (the bus in `node.py`, a fake in unit tests); the dataset through
`protocols.push_dataset.DatasetWriter`. A push is written whole or not at all: a failure anywhere before the
sample is on disk drops it, and the next attempt starts from a fresh localisation."""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lab_config.cell import CellConfig
from protocols.messages import ObjectPose, PushRequest, PushResult, PushSample, SE2Pose
from protocols.messages.push import SNAPSHOT_MOMENTS
from protocols.push_dataset import DatasetWriter
from protocols.push_geometry import thesis_inputs
from services.explorer.config import ExplorerConfig
from services.explorer.push_choice import coverage_of, draw_candidates, pick
from services.explorer.push_sampler import NoAcceptablePush, ZonedPush
from services.runtime.link_error import LinkError

log = logging.getLogger("pushlab.explorer")


class ExplorationLink(Protocol):
    def localize(self, timeout_s: float) -> ObjectPose: ...

    def execute(self, request: PushRequest, timeout_s: float) -> PushResult: ...

    def reset_box(self, reason: str) -> None: ...

    def park(self, reason: str) -> bool: ...

    def predict_spreads(self, pushes: np.ndarray, box_pose: SE2Pose, timeout_s: float) -> np.ndarray:
        """The announced model's predicted SE(2) spread (1 sigma, m) of each of (n, 5) thesis inputs for a box at
        `box_pose`; LinkError when no model with uncertainty answers within `timeout_s`."""

    def fetch_frame(self, seq: int, after_ns: int) -> tuple[bytes, str] | None:
        """The encoded image of frame `seq` stamped at or after `after_ns`, with its file suffix."""

    def frame_at(self, stamp_ns: int) -> tuple[bytes, str] | None:
        """The encoded image of the frame stamped `stamp_ns` (the one a pose was measured on)."""

    def publish(self, sample: PushSample) -> None: ...


def _fallback_reason(text: str) -> str:
    """What kind of answer the learner failed with, for counting: its words without the figures or the key."""
    words = re.sub(r"\s*[(\[].*", "", text.rsplit(": ", 1)[-1])  # what follows in brackets is the instance
    return re.sub(r"[0-9.]+", "N", words)[:60]


@dataclass
class PendingCounts:
    """What happened since the last written sample: recorded in the next one, so the dataset's rows carry every
    count (a restart loses none that was written)."""

    rejections: int = 0
    interventions: int = 0
    localize_retries: int = 0


class PushExplorer:
    def __init__(
        self,
        cfg: ExplorerConfig,
        cell: CellConfig,
        link: ExplorationLink,
        writer: DatasetWriter,
        session: str,
        on_event: Callable[[str, str, str], None] = lambda level, event, message: None,
        starts: Sequence[SE2Pose] = (),
    ) -> None:
        """`starts`: where this robot's samples already in the dataset started (a restart steers on)."""
        self.cfg, self.cell, self.link, self.writer = cfg, cell, link, writer
        self.coverage = coverage_of(cfg, cell).add_all(starts)
        self.session = session
        self.on_event = on_event
        self.dataset = writer.folder.name
        self.pending = PendingCounts()
        self.last_pose: ObjectPose | None = None
        self.failed_pushes = 0
        #: draws chosen by coverage alone because the learner did not answer (strategy "uncertainty"), by reason
        self.fallbacks: dict[str, int] = {}
        self._attempt = 0

    @property
    def written(self) -> int:
        """Samples of this robot in the dataset (including those written before a restart)."""
        prefix = f"{self.cfg.robot_id}-"
        return sum(1 for s in self.writer.sample_ids if s.startswith(prefix))

    @property
    def done(self) -> bool:
        return self.written >= self.cfg.pushes_count

    def step(self) -> PushSample | None:
        """One attempt: a written sample, or None after an intervention or a failed push. LinkError when a service
        of the lab cannot be reached (retry later: nothing was written)."""
        n = self.written
        rng = np.random.default_rng([self.cfg.seed, n, self._attempt])
        self._attempt += 1
        start = self.last_pose if self.last_pose is not None else self._localize()
        self.last_pose = None  # reused only straight after a written sample
        try:
            drawn = draw_candidates(rng, self.cfg, self.cell, start.pose)
        except NoAcceptablePush as exc:
            self.pending.rejections += self.cfg.max_rejections_count
            self._intervene(str(exc))
            return None
        spreads = self._spreads(drawn, start.pose) if drawn and len(drawn) > 1 else None
        zoned = None if drawn is None else pick(rng, self.cfg, self.cell, start.pose, drawn, self.coverage, spreads)
        if zoned is None:
            p = start.pose
            self._intervene(f"box in the emergency zone at ({p.x_m:.3f}, {p.y_m:.3f}) m")
            return None
        self.pending.rejections += zoned.rejections
        sample_id = f"{self.cfg.robot_id}-{n:06d}"
        request = PushRequest(
            request_id=f"{sample_id}.{self._attempt}",
            object_pose=start.pose,
            push=zoned.push,
            snapshots=self.cfg.snapshots,
        )
        try:
            result = self.link.execute(request, self.cfg.push_timeout_s)
        except LinkError:
            self.failed_pushes += 1
            raise
        if not result.ok:
            self.failed_pushes += 1
            self.on_event("warning", "push_failed", f"{request.request_id}: {result.reason}"[:300])
            return None
        result_pose = self._localize()
        # snapshot 3 is the frame P' was measured on: after the push, the arm clear of the view
        frames = self._snapshot_frames(result, result_pose.stamp_ns) if self.cfg.snapshots else []
        missing = [moment for moment, frame in zip(SNAPSHOT_MOMENTS, frames, strict=True) if frame is None]
        if missing:  # a camera restarted mid-push took none: the sample would not be whole, so it is not written
            self.failed_pushes += 1
            self.on_event(
                "warning",
                "snapshot_missing",
                f"{request.request_id}: no {' or '.join(missing)} frame; the push is not written, the next starts "
                "from a fresh localisation",
            )
            return None
        files = tuple(self._store(sample_id, moment, f) for moment, f in zip(SNAPSHOT_MOMENTS, frames, strict=True))
        sample = PushSample(
            stamp_ns=result_pose.stamp_ns,
            sample_id=sample_id,
            dataset=self.dataset,
            session=self.session,
            robot=self.cfg.robot_id,
            protocol=self.cfg.protocol,
            object_variant=self.cell.box.variant,
            zone=zoned.zone,
            push=zoned.push,
            start_pose=start.pose,
            result_pose=result_pose.pose,
            start_stamp_ns=start.stamp_ns,
            push_started_ns=result.started_ns,
            contact_ns=result.contact_ns or 0,
            push_finished_ns=result.finished_ns,
            rejections_count=self.pending.rejections,
            interventions_count=self.pending.interventions,
            localize_retries_count=self.pending.localize_retries,
            snapshot_files=files,
        )
        self.writer.add(sample)  # on disk from here on
        self.coverage.add(start.pose)
        self.pending = PendingCounts()
        self.last_pose = result_pose
        self._attempt = 0
        try:
            self.link.publish(sample)
        except LinkError as exc:  # the dataset has it; the session log misses it, and says so
            self.on_event("warning", "sample_not_published", f"{sample_id}: {exc}"[:300])
        return sample

    # --- parts ------------------------------------------------------------------------------------------
    def _localize(self) -> ObjectPose:
        """A settled pose; after a failure, park the arm clear of the view and try again (counted)."""
        for attempt in range(self.cfg.localize_retries_count + 1):
            try:
                return self.link.localize(self.cfg.localize_timeout_s)
            except LinkError as exc:
                if attempt == self.cfg.localize_retries_count:
                    raise
                self.pending.localize_retries += 1
                self.on_event("warning", "localize_retry", f"{exc}; parking the arm and trying again"[:300])
                self.link.park(f"localisation failed: {exc}"[:200])
        raise AssertionError("unreachable")

    def _spreads(self, drawn: list[ZonedPush], pose: SE2Pose) -> np.ndarray | None:
        """The learner's spreads of the draws (strategy "uncertainty"); None, counted, when it cannot say in time:
        a slow or absent learner never holds exploration up."""
        if self.cfg.strategy != "uncertainty":
            return None
        try:
            spreads = self.link.predict_spreads(
                thesis_inputs([z.push for z in drawn]), pose, self.cfg.predict_timeout_s
            )
            spreads = np.asarray(spreads, dtype=float)
            if spreads.shape != (len(drawn),) or not np.all(np.isfinite(spreads)) or np.any(spreads < 0):
                # a model answering NaN or garbage is no answer: coverage chooses, and the kind is counted
                raise LinkError(
                    f"predict: spreads that are not {len(drawn)} finite values >= 0 ({spreads.tolist()})"[:200]
                )
            return spreads
        except LinkError as exc:
            reason = _fallback_reason(str(exc))
            self.fallbacks[reason] = self.fallbacks.get(reason, 0) + 1
            n = self.fallbacks[reason]
            if n == 1 or n % 100 == 0:
                self.on_event("warning", "uncertainty_fallback", f"chosen by coverage ({n} so far): {exc}"[:300])
            return None

    def _intervene(self, reason: str) -> None:
        self.link.reset_box(reason)
        self.pending.interventions += 1
        self.on_event("warning", "intervention", f"box put back: {reason}"[:300])

    def _snapshot_frames(self, result: PushResult, after_stamp_ns: int) -> list[tuple[bytes, str] | None]:
        """The frames of the snapshot moments (None where the camera has none): at Start and at contact by the
        robot's trigger, after: the frame P' was measured on."""
        seqs = list(result.snapshot_seqs)
        if len(seqs) != len(SNAPSHOT_MOMENTS) - 1:  # the robot took none (it was not asked, or cannot)
            seqs = [-1] * (len(SNAPSHOT_MOMENTS) - 1)
        frames = [self.link.fetch_frame(seq, result.started_ns) if seq >= 0 else None for seq in seqs]
        return [*frames, self.link.frame_at(after_stamp_ns)]

    def _store(self, sample_id: str, moment: str, frame: tuple[bytes, str] | None) -> str:
        assert frame is not None
        data, suffix = frame
        return self.writer.write_snapshot(sample_id, moment, data, suffix)
