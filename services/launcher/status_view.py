"""The launcher's terminal view: one row per supervised service."""

from __future__ import annotations

from rich.table import Table

from protocols.messages import ServiceStatus

STATE_STYLE = {
    "pending": "dim",
    "starting": "yellow",
    "running": "green",
    "restarting": "yellow",
    "failed": "bold red",
    "stopped": "dim",
    "unreachable": "bold magenta",
}


def status_table(session_id: str, statuses: list[ServiceStatus], elapsed_s: float) -> Table:
    table = Table(title=f"pushlab session {session_id}  ({elapsed_s:.0f} s)", expand=False)
    for column in ("service", "host", "state", "pid", "restarts", "heartbeat age", "detail"):
        table.add_column(column)
    for st in statuses:
        age = "-" if st.last_heartbeat_age_s is None else f"{st.last_heartbeat_age_s:.2f} s"
        table.add_row(
            st.service,
            st.host or "-",
            f"[{STATE_STYLE[st.state]}]{st.state}[/]",
            str(st.pid or "-"),
            str(st.restarts),
            age,
            st.detail,
        )
    return table
