"""What `pushlab bench soak` prints and draws: per-service memory and descriptors, zones, the soak figure."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table

from services.tools.bench.soak_figures import FD_SLACK_COUNT, RSS_GROWTH_GOAL, WARMUP_FRACTION, SoakFigures


def service_table(figures: SoakFigures) -> Table:
    table = Table(title=f"every service after warm-up (the first {WARMUP_FRACTION:.0%} of the pushes)")
    for col in ("service", "RSS start MB", "RSS peak MB", "RSS end MB", "growth", "MB / 1000 pushes", "fds", "pids"):
        table.add_column(col, justify="right")
    for s in figures.services:
        colour = "green" if s.rss_ok else "red"
        fds = f"{s.fds_start} -> {s.fds_max}"
        table.add_row(
            s.service,
            f"{s.rss_start_mb:.0f}",
            f"{s.rss_peak_mb:.0f}",
            f"{s.rss_end_mb:.0f}",
            f"[{colour}]{s.growth:+.1%}[/]",
            f"{s.slope_mb_per_kpush:+.2f}",
            fds if s.fds_ok else f"[red]{fds}[/]",
            str(s.pids) if s.pids == 1 else f"[red]{s.pids}[/]",
        )
    return table


def run_lines(figures: SoakFigures) -> list[str]:
    z = figures.zones
    last = figures.samples[-1] if figures.samples else None
    return [
        f"pushes: {figures.pushes} in {figures.seconds:.0f} s ({figures.rate_per_h:,.0f} pushes/h, fast mode)",
        f"session log: {(last.mcap_bytes if last else 0) / 1e9:.2f} GB ({figures.mcap_mb_per_kpush:.0f} MB per "
        "1000 pushes)",
        f"restarts: {figures.restarts or 'none'}",
        f"zones: {z.excursions} push(es) ended in the emergency zone, {z.interventions} intervention(s), "
        f"{z.unrecovered} not put back, {z.started_in_emergency} started there, {z.true_off_table} true pose(s) "
        "off the table",
        f"thresholds (the table's colours): RSS growth <= {RSS_GROWTH_GOAL:.0%}, descriptors +{FD_SLACK_COUNT} at most",
    ]


def soak_plot(figures: SoakFigures, path: Path) -> Path:
    """RSS and descriptors of every service, and the session log's size, over the pushes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (rss_ax, fd_ax, log_ax) = plt.subplots(3, 1, figsize=(8, 9), dpi=110, sharex=True)
    names = [s.service for s in figures.services]
    warm = WARMUP_FRACTION * figures.wanted
    for name in names:
        rows = [(s.pushes, p) for s in figures.samples for p in s.processes if p.service == name]
        rss_ax.plot([n for n, _ in rows], [p.rss_mb for _, p in rows], label=name)
        fd_ax.plot([n for n, _ in rows], [p.fds for _, p in rows], label=name)
    log_ax.plot([s.pushes for s in figures.samples], [s.mcap_bytes / 1e9 for s in figures.samples], color="k")
    for ax in (rss_ax, fd_ax, log_ax):
        ax.axvline(warm, color="grey", linestyle=":", linewidth=1)
        ax.grid(True, alpha=0.3)
    rss_ax.set_ylabel("RSS [MB]")
    rss_ax.set_title(f"soak: {figures.pushes} pushes, {figures.seconds / 3600:.2f} h (dotted: end of warm-up)")
    rss_ax.legend(fontsize=8, ncol=3)
    fd_ax.set_ylabel("open file descriptors")
    log_ax.set_ylabel("session log [GB]")
    log_ax.set_xlabel("pushes")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
