"""The executors' link to an in-process cell (`services.tools.in_process_cell`): the sim's physics with its process
noise, the robot's push motions and the camera's tag localisation on rendered frames, in this process. What
`pushlab bench plan` and `pushlab report plans` execute against; the lab's own link is the planner node's."""

from __future__ import annotations

from protocols.messages import PushSpec, SE2Pose
from services.runtime.link_error import LinkError
from services.tools.in_process_cell import InProcessCell, ProtectiveStop, PushRefused


class InProcessLink:
    """Also records where the box really was at each localisation (`truth`, evaluation only)."""

    def __init__(self, cell: InProcessCell) -> None:
        self.cell = cell
        self.truth: list[SE2Pose] = []

    def localize(self) -> SE2Pose:
        """A settled pose; when none comes the arm goes to its park point, clear of the view, and it tries once
        more (as the explorer does through the robot service)."""
        try:
            pose = self.cell.localize()[0].pose
        except RuntimeError:
            self.cell.park()
            try:
                pose = self.cell.localize()[0].pose
            except RuntimeError as exc:
                raise LinkError(f"localize (after parking the arm): {exc}") from None
        self.truth.append(self.cell.true_pose())
        return pose

    def push(self, object_pose: SE2Pose, push: PushSpec) -> None:
        try:
            self.cell.push(object_pose, push)
        except PushRefused as exc:
            raise LinkError(f"push refused: {exc}") from None
        except ProtectiveStop as exc:  # the robot service answers such a push as failed, after making it safe
            raise LinkError(f"push failed: {exc}") from None
