"""The fields every service's lab_config block has, whatever the service; each service's model
(`services/<name>/config.py`) extends it."""

from __future__ import annotations

from pydantic import Field

from lab_config.blocks import ConfigBlock
from lab_config.cell import CellConfig
from protocols.keys import _NAME


class ServiceConfig(ConfigBlock):
    """Base of each service's config model (`services/<name>/config.py`)."""

    enabled: bool = True
    host: str | None = Field(
        default=None,
        pattern=_NAME.pattern,
        description="the `[hosts.<name>]` machine that runs it (its host agent starts it); none: the launcher's",
    )
    module: str | None = Field(default=None, description="python module to run with -m; defaults to services.<name>")
    heartbeat_period_s: float = Field(default=0.5, gt=0, le=10, description="heartbeat publish period")
    process_nice: int = Field(
        default=0,
        ge=-20,
        le=19,
        description="scheduling niceness of the service (its threads and child processes inherit it); below 0 "
        "needs root or CAP_SYS_NICE, else a warning and no change",
    )

    def problems_with_cell(self, cell: CellConfig) -> list[tuple[str, str]]:
        """(field, problem) where this block does not fit the lab's `[cell]`; none by default."""
        return []
