"""Benchmark figures (matplotlib, headless), written beside the printed tables."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def error_cdf_plot(series: dict[str, list[float]], scale: float, unit: str, title: str, path: Path) -> Path:
    """Cumulative distribution of errors per pipeline (the thesis's before/after comparison as a figure); an inf
    value is a case that failed: it counts in the fractions and the curve stops short of 1."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for name, values in series.items():
        every = np.sort(np.asarray(values, dtype=float) * scale)  # inf: a case that failed (never reaches 1)
        v = every[np.isfinite(every)]
        if v.size:
            median = float(np.percentile(every, 50, method="inverted_cdf"))
            failed = f", {every.size - v.size} failed" if every.size > v.size else ""
            ax.plot(v, np.arange(1, v.size + 1) / every.size, label=f"{name} (median {median:.2f} {unit}{failed})")
    ax.set_xscale("log")
    ax.set_xlabel(f"error [{unit}]")
    ax.set_ylabel("fraction of poses")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def yaw_sweep_plot(
    series: dict[str, tuple[list[float], list[float]]], references: dict[str, float], path: Path
) -> Path:
    """Box rotation per push over the box's world yaw, each with its quasi-static reference as a dashed line."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for name, (x, y) in series.items():
        (line,) = ax.plot(x, y, marker=".", label=name)
        ax.axhline(references[name], color=line.get_color(), linestyle="--", linewidth=0.8)
    ax.set_xlabel("box world yaw [deg]")
    ax.set_ylabel("box rotation by the push [deg]")
    ax.set_title("push result over the box's world yaw (dashed: quasi-static reference)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
