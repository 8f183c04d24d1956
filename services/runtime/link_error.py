"""The one error a service's logic raises when another part of the lab could not do what it asked: a service over
the bus (robot, camera, sim) that did not answer, refused or lost the pose, or the in-process cell standing in for
them. The logic (explorer, planner executor) depends on its links through small interfaces and catches this."""

from __future__ import annotations


class LinkError(RuntimeError):
    """A part of the lab did not answer or refused; the text says which request and why."""
