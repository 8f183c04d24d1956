"""Turn a LabView into the monitor's terminal screen."""

from __future__ import annotations

from rich.console import Group
from rich.table import Table

from services.tools.monitor.lab_view import LabView


def render(view: LabView, now_s: float, endpoint: str) -> Group:
    services = Table(title=f"lab {view.lab_id} via {endpoint}", expand=False)
    for col in ("service", "host", "health", "heartbeat age", "supervisor", "restarts", "detail"):
        services.add_column(col)
    for name, health in sorted(view.services.items()):
        age = health.age_s(now_s)
        alive = health.alive(now_s)
        health_text = f"[green]{health.state}[/]" if alive else "[red]silent[/]"
        sup = health.supervision
        services.add_row(
            name,
            (sup.host or "-") if sup else "-",
            health_text,
            "-" if age is None else f"{age:.1f} s",
            sup.state if sup else "-",
            str(sup.restarts) if sup else "-",
            health.detail or (sup.detail if sup else ""),
        )
    traffic = Table(title="traffic", expand=False)
    for col, justify in (("key", "left"), ("count", "right"), ("rate Hz", "right")):
        traffic.add_column(col, justify=justify)  # type: ignore[arg-type]
    for key, count, rate in view.key_rows(now_s):
        traffic.add_row(key, str(count), f"{rate:.1f}")
    state = Table(title="latest", expand=False, show_header=False)
    state.add_column("what")
    state.add_column("value")
    if view.arm is not None:
        p = view.arm.tcp_pose
        state.add_row(
            "arm TCP",
            f"({p.x_m:.3f}, {p.y_m:.3f}, {p.z_m:.3f}) m"
            + ("  [red]PROTECTIVE STOP[/]" if view.arm.protective_stop else ""),
        )
    else:
        state.add_row("arm TCP", "-")
    if view.object_pose is not None:
        q = view.object_pose.pose
        state.add_row(
            "object pose",
            f"x {q.x_m:.3f} m  y {q.y_m:.3f} m  yaw {q.yaw_rad:.3f} rad (quality {view.object_pose.quality:.2f})",
        )
    else:
        state.add_row("object pose", "-")
    if view.hub is not None:
        h = view.hub
        guard = "access control on" if h.access_control else "[red]access control OFF[/]"
        worst = (
            f"; most: {h.denied[0].role} {h.denied[0].operation} {h.denied[0].key} x{h.denied[0].count}"
            if h.denied
            else ""
        )
        state.add_row("hub", f"{guard}, {h.denied_total} refused{worst}")
    state.add_row("push samples", str(view.sample_count))
    state.add_row("invalid payloads", str(view.invalid_count))
    for ev in list(view.events)[-3:]:
        state.add_row(f"event {ev.service}", f"{ev.level}: {ev.event} {ev.message}")
    return Group(services, traffic, state)
