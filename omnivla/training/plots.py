"""Loss curves as PNG, drawn with OpenCV so no plotting library is needed."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from omnivla.perception.preview import write_png


def line_plot(
    series: dict[str, tuple[Sequence[float], Sequence[float]]], title: str, size=(640, 360)
) -> np.ndarray:
    """A minimal x/y line plot (no plotting library needed): one colour per series, min/max labels."""
    w, h = size
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    pad_l, pad_r, pad_t, pad_b = 50, 10, 24, 24
    xs = [x for xs_, _ in series.values() for x in xs_]
    ys = [y for _, ys_ in series.values() for y in ys_]
    if not xs:
        raise ValueError("line_plot needs at least one point")
    x0, x1 = min(xs), max(xs) if max(xs) > min(xs) else min(xs) + 1
    y0, y1 = min(ys), max(ys) if max(ys) > min(ys) else min(ys) + 1

    def px(x: float, y: float) -> tuple[int, int]:
        u = pad_l + (x - x0) / (x1 - x0) * (w - pad_l - pad_r)
        v = h - pad_b - (y - y0) / (y1 - y0) * (h - pad_t - pad_b)
        return int(round(u)), int(round(v))

    cv2.rectangle(img, (pad_l, pad_t), (w - pad_r, h - pad_b), (180, 180, 180), 1)
    colours = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40)]
    for i, (name, (sx, sy)) in enumerate(series.items()):
        colour = colours[i % len(colours)]
        points = np.array([px(x, y) for x, y in zip(sx, sy, strict=True)], dtype=np.int32)
        cv2.polylines(img, [points], False, colour, 1, cv2.LINE_AA)
        cv2.putText(img, name, (w - 140, pad_t + 14 + 14 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1)
    text = (0, 0, 0)
    cv2.putText(img, title, (pad_l, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, text, 1, cv2.LINE_AA)
    cv2.putText(img, f"{y1:.3g}", (2, pad_t + 8), cv2.FONT_HERSHEY_SIMPLEX, 0.35, text, 1)
    cv2.putText(img, f"{y0:.3g}", (2, h - pad_b), cv2.FONT_HERSHEY_SIMPLEX, 0.35, text, 1)
    cv2.putText(img, f"{x0:g}", (pad_l, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.35, text, 1)
    cv2.putText(img, f"{x1:g}", (w - pad_r - 40, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.35, text, 1)
    return img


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
    return write_png(out_png, line_plot(series, title=f"{', '.join(series)} per step"))
