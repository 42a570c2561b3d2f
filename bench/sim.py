"""Synthetic tabletop throughput: frames/s of scene + RGB + every sensor's raw frame + masks + expert action.

Run pinned to one core for the figure the speed target refers to, e.g.
``OMP_NUM_THREADS=1 taskset -c 0 python bench/sim.py``. Prints a summary line and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time

from omnivla.registry import SENSORS
from omnivla.sim.tabletop import TASKS, TabletopSim


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=10, help="episodes per task")
    parser.add_argument("--size", type=int, default=64, help="square RGB image size")
    parser.add_argument("--sensors", default="thermal,mmwave,acoustic")
    args = parser.parse_args()
    names = [n for n in args.sensors.split(",") if n]
    sim = TabletopSim({n: SENSORS.build(n) for n in names}, image_size=(args.size, args.size))
    sim.run_episode(TASKS[0], 0)  # warm-up: steering matrices, sample grids, imports
    frames, start = 0, time.perf_counter()
    for seed in range(args.episodes):
        for task in TASKS:
            frames += len(sim.run_episode(task, seed).frames)
    elapsed = time.perf_counter() - start
    fps = frames / elapsed
    print(
        f"sim: {frames} frames in {elapsed:.2f} s = {fps:.0f} frames/s "
        f"({args.size}x{args.size}, sensors {names})"
    )
    print(
        json.dumps(
            {
                "bench": "sim",
                "frames": frames,
                "seconds": round(elapsed, 3),
                "fps": round(fps, 1),
                "image_size": args.size,
                "sensors": names,
            }
        )
    )


if __name__ == "__main__":
    main()
