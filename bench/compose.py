"""Sensor-image composition and precompute throughput.

1. Composition of three sensors into 480 x 640 frames (calibrate + colormap + eq. 3 blend), frames/s on one
   core: the pipeline's code (``SensorPipeline.render_batch`` / ``images``: ``roi.compose_masked``, which
   calibrates and colours only inside the mask's bounding box) against a baseline of the same calls written
   naively per frame (full-frame calibrate + colormap, the skeleton's ``np.where`` blend). Both must give
   identical pixels (exact equality, checked on several masks). Preprocessing (beamforming) is timed apart:
   it is the sensors' cost, not composition.
2. Precompute throughput (frames/s) with the tiny random Grounded SAM 2 on CPU over a small synthetic
   dataset; the compute phase and the whole command (including writing the dataset).

Run pinned to one core: ``OMP_NUM_THREADS=1 taskset -c 0 python bench/compose.py``. Frames/s are the best
of ``--repeats`` interleaved runs of ``--frames`` frames each. Prints figures and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.representation import compose
from omnivla.perception.roi import SensorFrame, compose_masked
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS

SENSOR_NAMES = ("thermal", "mmwave", "acoustic")


def raw_frames(sensors, n: int, seed: int = 0) -> list[dict]:
    """Plausible raw frames: noise around ambient for thermal, noise for the arrays, in native formats."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        frame = {}
        for name, s in sensors.items():
            shape = s.raw_spec().shape
            stored = rng.standard_normal(shape).astype(np.float32)
            if name == "thermal":
                stored = 25.0 + 8.0 * stored
            frame[name] = s.from_storage(stored)
        out.append(frame)
    return out


def naive(sensors, maps, rgb, mask, hw):
    """Baseline: the same OpenCV/NumPy calls per frame, blended with a float np.where per sensor."""
    out = {}
    for name, s in sensors.items():
        image = s.colormap(s.calibrate(maps[name], hw))
        out[name] = np.where(mask[..., None], image, rgb)
    return out


def pipeline_chain(sensors, maps, rgb, mask, hw):
    """What SensorPipeline.render_batch does after preprocessing and segmentation (full_maps=False)."""
    frames = {name: SensorFrame(s, maps[name], hw) for name, s in sensors.items()}
    return compose_masked(rgb, frames, {name: mask for name in sensors})


def check_masks(hw) -> dict[str, np.ndarray]:
    """Masks the equality check runs on: the timed box, two blobs, one touching the corner, empty, full."""
    yy, xx = np.mgrid[: hw[0], : hw[1]]
    box = np.zeros(hw, bool)
    box[100:300, 200:450] = True
    blobs = ((yy - 80) ** 2 + (xx - 90) ** 2 < 40**2) | ((yy - 400) ** 2 + (xx - 560) ** 2 < 60**2)
    corner = (yy < 50) & (xx > hw[1] - 70)
    return {
        "box": box,
        "blobs": blobs,
        "corner": corner,
        "empty": np.zeros(hw, bool),
        "full": np.ones(hw, bool),
    }


def bench_compose(n: int, repeats: int = 5, hw=(480, 640)) -> dict:
    sensors = {name: SENSORS.build(name) for name in SENSOR_NAMES}
    raws = raw_frames(sensors, 4)
    t0 = time.perf_counter()
    maps = [{name: s.preprocess(r[name]) for name, s in sensors.items()} for r in raws]
    preprocess_ms = (time.perf_counter() - t0) / len(raws) * 1e3
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (*hw, 3), dtype=np.uint8)
    masks = check_masks(hw)
    mask = masks["box"]
    for fn in (naive, pipeline_chain):  # warm-up (LUTs, matrices, remap tables)
        fn(sensors, maps[0], rgb, mask, hw)
    for label, m in masks.items():  # exact: the region path gives the full frame's pixels bit for bit
        for frame_maps in maps:
            a = naive(sensors, frame_maps, rgb, m, hw)
            b = pipeline_chain(sensors, frame_maps, rgb, m, hw)
            assert all(np.array_equal(a[k], b[k]) for k in a), f"pipeline differs from the baseline ({label})"
    best = {"naive": float("inf"), "pipeline": float("inf")}
    for _ in range(repeats):  # interleaved; the fastest run of each is the one least disturbed by other load
        for label, fn in (("naive", naive), ("pipeline", pipeline_chain)):
            t0 = time.perf_counter()
            for i in range(n):
                fn(sensors, maps[i % len(maps)], rgb, mask, hw)
            best[label] = min(best[label], time.perf_counter() - t0)
    result = {label: n / t for label, t in best.items()}
    # the production entry point, SensorPipeline.images: preprocess + a fixed-box segmenter + eq. 3
    pipe = SensorPipeline(
        sensors=sensors,
        mode="masked",
        segmenter=SEGMENTERS.build("boxes", boxes=[[200, 100, 450, 300]], fractions=False),
        prompter=PROMPTERS.build("static"),
        alpha=1.0,
        rgb_key="observation.images.top",
    )
    box_mask = pipe.segmenter.segment(rgb, [])
    got = pipe.images(rgb, raws[0], "task")
    want = naive(sensors, maps[0], rgb, box_mask, hw)
    assert all(np.array_equal(got[k], want[k]) for k in want), (
        "SensorPipeline.images differs from the baseline"
    )
    best_images = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(n):
            pipe.images(rgb, raws[i % len(raws)], "task")
        best_images = min(best_images, time.perf_counter() - t0)
    result["images"] = n / best_images
    # where the time goes, per sensor and stage (ms per frame)
    stages = {}
    for name, s in sensors.items():
        m = maps[0][name]
        t0 = time.perf_counter()
        for _ in range(20):
            aligned = s.calibrate(m, hw)
        t1 = time.perf_counter()
        for _ in range(20):
            image = s.colormap(aligned)
        t2 = time.perf_counter()
        for _ in range(20):
            compose("masked", rgb, {name: image}, {name: mask})
        t3 = time.perf_counter()
        for _ in range(20):
            compose_masked(rgb, {name: SensorFrame(s, m, hw)}, {name: mask})
        t4 = time.perf_counter()
        stages[name] = {
            "calibrate_ms": (t1 - t0) / 20 * 1e3,
            "colormap_ms": (t2 - t1) / 20 * 1e3,
            "blend_ms": (t3 - t2) / 20 * 1e3,
            "region_ms": (t4 - t3) / 20 * 1e3,
        }
    return {
        "naive_fps": result["naive"],
        "pipeline_fps": result["pipeline"],
        "images_fps": result["images"],
        "preprocess_ms": preprocess_ms,
        "stages": stages,
    }


def bench_precompute(episodes: int, length: int) -> dict:
    from omnivla.data.precompute import precompute
    from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
    from omnivla.perception.pipeline import SensorPipeline
    from omnivla.perception.tiny_models import write_tiny_grounded_sam2

    with tempfile.TemporaryDirectory() as tmp:
        spec = SyntheticSpec(episodes_per_task=episodes, episode_length=length)
        repo_id, root = ensure_synthetic_dataset(spec, Path(tmp) / "data")
        det, sam = write_tiny_grounded_sam2(Path(tmp) / "models")
        seg = {"plugin": "grounded_sam2", "detector": str(det), "sam": str(sam), "device": "cpu"}
        pipe = SensorPipeline.from_config(
            {n: {"plugin": n} for n in SENSOR_NAMES},
            {"mode": "masked"},
            seg,
            {"plugin": "static"},
            rgb_key="observation.images.top",
        )
        t0 = time.perf_counter()
        result = precompute(repo_id, root, pipe, Path(tmp) / "out", videos=False, progress=False)
        total = time.perf_counter() - t0
    return {
        "frames": result.frames,
        "compute_fps": result.frames_per_s,
        "end_to_end_fps": result.frames / total,
        "image_hw": list(spec.image_size),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of --frames each; the best counts")
    parser.add_argument("--episodes", type=int, default=2, help="synthetic episodes per task (precompute)")
    parser.add_argument("--length", type=int, default=20)
    parser.add_argument("--skip-precompute", action="store_true")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    c = bench_compose(args.frames, args.repeats)
    print(
        f"compose 3 sensors @ 480x640, one core: pipeline {c['pipeline_fps']:.1f} frames/s, "
        f"naive baseline {c['naive_fps']:.1f} frames/s (target >= 300)"
        f"; preprocess {c['preprocess_ms']:.1f} ms"
    )
    print(f"SensorPipeline.images (preprocess + boxes segmenter + eq. 3): {c['images_fps']:.1f} frames/s")
    for name, st in c["stages"].items():
        print(
            f"  {name:9s} full frame: calibrate {st['calibrate_ms']:.2f} ms  colormap "
            f"{st['colormap_ms']:.2f} ms  blend {st['blend_ms']:.2f} ms; in the mask's box, all stages: "
            f"{st['region_ms']:.2f} ms"
        )
    record = {
        "bench": "compose",
        "cpu_threads": 1,
        "omp": os.environ.get("OMP_NUM_THREADS"),
        "frames": args.frames,
        "repeats": args.repeats,
        **c,
    }
    if not args.skip_precompute:
        p = bench_precompute(args.episodes, args.length)
        print(
            f"precompute, tiny grounded_sam2 on CPU, {p['frames']} frames {p['image_hw']}: "
            f"{p['compute_fps']:.1f} frames/s compute, {p['end_to_end_fps']:.1f} frames/s end to end"
        )
        record["precompute"] = p
    record["gpu"] = torch.cuda.is_available()
    print(json.dumps(record))


if __name__ == "__main__":
    main()
