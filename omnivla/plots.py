"""Every chart the framework draws, with matplotlib: the training loss curves (``loss.png``) and a sweep's
success rates (the report's bar charts and Fig. 6-style curves). Figures are built without pyplot's global
state (``matplotlib.figure.Figure``), so plotting is safe in training callbacks and worker threads."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure


def save_png(figure: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100, bbox_inches="tight")
    return path


def loss_figure(series: dict[str, tuple[Sequence[float], Sequence[float]]], title: str) -> Figure:
    """One line per series (x: step, y: loss)."""
    if not any(len(xs) for xs, _ in series.values()):
        raise ValueError("loss_figure needs at least one point")
    figure = Figure(figsize=(6.4, 3.6))
    ax = figure.add_subplot()
    for name, (xs, ys) in series.items():
        ax.plot(list(xs), list(ys), label=name, linewidth=1)
    ax.set(title=title, xlabel="step", ylabel="loss")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure


def plot_metrics(
    csv_path: str | Path, out_png: str | Path, keys: Sequence[str] = ("train/loss", "val/loss")
) -> Path | None:
    """``loss.png`` from Lightning's CSV log; None when there is nothing to plot yet."""
    series: dict[str, tuple[list[float], list[float]]] = {}
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            for key in keys:
                if row.get(key):
                    xs, ys = series.setdefault(key, ([], []))
                    xs.append(float(row["step"]))
                    ys.append(float(row[key]))
    if not series:
        return None
    return save_png(loss_figure(series, f"{', '.join(series)} per step"), out_png)


def success_bars(columns: Sequence[str], series: dict[str, Sequence[float | None]], title: str) -> Figure:
    """Grouped bars: one group per column (task), one bar per series (method), success rate in [0, 1] shown
    in percent; a missing value (failed or unfinished run) has no bar."""
    figure = Figure(figsize=(max(4.0, 1.4 * len(columns) + 2.5), 3.2))
    ax = figure.add_subplot()
    width = 0.8 / max(len(series), 1)
    for i, (label, values) in enumerate(series.items()):
        xs = [j - 0.4 + (i + 0.5) * width for j, v in enumerate(values) if v is not None]
        ax.bar(xs, [100 * v for v in values if v is not None], width=width, label=label)
    ax.set_xticks(range(len(columns)), list(columns))
    ax.set(title=title, ylabel="success rate (%)", ylim=(0, 100))
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    return figure


def success_lines(
    panels: dict[str, dict[str, list[tuple[float, float]]]], x_label: str, title: str
) -> Figure:
    """One panel per task: success rate (percent) against x, one line per series (Fig. 6 style)."""
    figure = Figure(figsize=(3.6 * max(len(panels), 1), 3.2))
    axes = figure.subplots(1, max(len(panels), 1), squeeze=False)[0]
    for ax, (task, lines) in zip(axes, panels.items(), strict=False):
        for label, points in lines.items():
            xs, ys = zip(*sorted(points), strict=True)
            ax.plot(xs, [100 * y for y in ys], marker="o", label=label)
        ax.set(title=f"{title}: {task}", xlabel=x_label, ylim=(0, 100))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (%)")
    axes[0].legend(fontsize="small")
    return figure
