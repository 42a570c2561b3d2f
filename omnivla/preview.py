"""``python -m omnivla.preview [--frames N] [--out DIR] <train.py overrides>``: PNG contact sheets, one per
sensor, of N frames of the configured dataset: RGB | calibrated sensor map | mask | sensor-masked image, one
row per frame (labelled with episode, frame and phrases), so a person sees at a glance whether calibration
and masks are right. The images come from the same :class:`SensorPipeline` training uses.

The contact-sheet helpers here also make the ``preview.png`` training writes at its start."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from omnivla.perception.pipeline import SensorPipeline

SCALE = 3
GAP = 4
TITLE_H = 18


def contact_sheet(rows: Sequence[Sequence[np.ndarray]], titles: Sequence[str], scale: int = 3) -> np.ndarray:
    """Grid of uint8 RGB tiles (rows x columns, equal sizes), nearest-upscaled, with a title per column."""
    if not rows or not rows[0]:
        raise ValueError("contact_sheet needs at least one row with one image")
    if any(len(r) != len(titles) for r in rows):
        raise ValueError(f"every row needs {len(titles)} images, one per title")
    h, w = rows[0][0].shape[:2]
    tile_h, tile_w = h * scale, w * scale
    gap = GAP
    sheet = np.full(
        (TITLE_H + len(rows) * (tile_h + gap), len(titles) * (tile_w + gap), 3), 255, dtype=np.uint8
    )
    for c, title in enumerate(titles):
        x = c * (tile_w + gap)
        cv2.putText(sheet, title[:24], (x + 2, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for r, row in enumerate(rows):
        for c, image in enumerate(row):
            if image.shape[:2] != (h, w):
                raise ValueError(f"tile ({r}, {c}) is {image.shape[:2]}, expected {(h, w)}")
            tile = cv2.resize(image, (tile_w, tile_h), interpolation=cv2.INTER_NEAREST)
            y, x = TITLE_H + r * (tile_h + gap), c * (tile_w + gap)
            sheet[y : y + tile_h, x : x + tile_w] = tile
    return sheet


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def pick_frames(total: int, n: int) -> list[int]:
    """``n`` frame indices spread evenly over the dataset (all of them when it is smaller)."""
    if n <= 0:
        raise ValueError(f"--frames must be >= 1, got {n}")
    return sorted(set(np.linspace(0, total - 1, num=min(n, total)).round().astype(int).tolist()))


def sheets(dataset, pipeline: SensorPipeline, indices: Sequence[int]) -> dict[str, np.ndarray]:
    """One contact sheet per sensor for the given absolute frame indices of a LeRobotDataset."""
    from omnivla.data.frames import FrameReader

    reader = FrameReader(dataset)
    frames = [(*reader.locate(index), reader.frame(index)) for index in indices]
    rendered = []
    for _, _, frame in frames:
        raw = pipeline.raw_frames(frame)
        pipeline.reset()  # frames are far apart: no tracking between them
        rendered.append(pipeline.render_batch([frame[pipeline.rgb_key]], [raw], [frame["task"]], [frame])[0])
    out = {}
    for name in pipeline.sensors:
        rows, labels = [], []
        for (ep, offset, frame), r in zip(frames, rendered, strict=True):
            mask = np.repeat(r.masks[name][..., None].astype(np.uint8) * 255, 3, axis=2)
            rows.append([frame[pipeline.rgb_key], r.raw[name], mask, r.masked[name]])
            labels.append(f"ep {ep} fr {offset}: {', '.join(r.phrases[name])}")
        titles = ["RGB", f"{name} calibrated", "mask", f"{name} masked"]
        sheet = contact_sheet(rows, titles, scale=SCALE)
        tile_h = rows[0][0].shape[0] * SCALE
        for i, label in enumerate(labels):  # row label on the RGB tile's bottom edge
            y = TITLE_H + i * (tile_h + GAP) + tile_h - 4
            cv2.putText(sheet, label[:40], (3, y), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 2, cv2.LINE_AA)
            cv2.putText(
                sheet, label[:40], (3, y), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA
            )
        out[name] = sheet
    return out


def main(argv: Sequence[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(prog="python -m omnivla.preview", description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--out", type=Path, default=Path("preview"))
    args, overrides = parser.parse_known_args(argv)
    from omnivla.data.configured import configured

    run = configured(overrides, preflight=True)
    pipeline, dataset = run.pipeline, run.dataset()
    paths = []
    for name, sheet in sheets(dataset, pipeline, pick_frames(len(dataset), args.frames)).items():
        paths.append(write_png(args.out / f"preview_{name}.png", sheet))
        print(f"wrote {paths[-1]}")
    return paths


if __name__ == "__main__":
    main(sys.argv[1:])
