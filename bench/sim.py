"""Simulator throughput, and the time of a 25-trial x 3-task closed-loop evaluation on MuJoCo.

``--sim tabletop`` (default): frames/s of the synthetic tabletop (scene + RGB + every sensor + masks).
``--sim mujoco``: steps/s of the MuJoCo SO-101 benchmark with every sensor simulated, per camera set: physics
(one control period), camera renders, the segmentation render for labels and the thermal camera, radar and
microphone forward models. ``--eval``: trains a tiny policy on MuJoCo demonstrations for a few steps, then
times ``evaluate()`` over 3 tasks x ``--trials`` (the issue's goal: 25 x 3 within 10 minutes on 2 cores).

Pin to one core for the per-core figures: ``OMP_NUM_THREADS=1 LP_NUM_THREADS=1 taskset -c 0 python
bench/sim.py --sim mujoco``. Prints figures and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from omnivla.registry import SENSORS

SENSOR_NAMES = ("thermal", "mmwave", "acoustic")


def bench_tabletop(episodes: int, size: int, names: list[str]) -> dict:
    from omnivla.sim.tabletop import TASKS, TabletopSim

    sim = TabletopSim({n: SENSORS.build(n) for n in names}, image_size=(size, size))
    sim.run_episode(TASKS[0], 0)  # warm-up: steering matrices, sample grids, imports
    frames, start = 0, time.perf_counter()
    for seed in range(episodes):
        for task in TASKS:
            frames += len(sim.run_episode(task, seed).frames)
    elapsed = time.perf_counter() - start
    print(f"tabletop: {frames} frames in {elapsed:.2f} s = {frames / elapsed:.0f} frames/s ({size}x{size})")
    return {"frames": frames, "seconds": round(elapsed, 3), "fps": round(frames / elapsed, 1)}


def bench_mujoco(episodes: int, size: int, names: list[str]) -> dict:
    from omnivla.sim.mujoco.env import MujocoSim

    sensors = {n: SENSORS.build(n) for n in names}
    out = {}
    for cameras in (("top",), ("top", "front", "wrist")):
        sim = MujocoSim(sensors, image_size=(size, size), episode_length=60, cameras=cameras)
        sim.run_episode("thermal", 0)  # warm-up
        steps, start = 0, time.perf_counter()
        for seed in range(episodes):
            for task in SENSOR_NAMES:
                live = sim.start(task, seed)
                try:
                    for action in live.expert:
                        live.frame()  # cameras, labels, every sensor's raw frame
                        live.command(action)  # one control period of physics
                        steps += 1
                finally:
                    live.close()
        elapsed = time.perf_counter() - start
        live = sim.start("thermal", 0)
        t0 = time.perf_counter()
        for _ in range(30):
            live.images()
        per_camera_fps = 30 * len(cameras) / (time.perf_counter() - t0)
        live.close()
        label = "+".join(cameras)
        print(
            f"mujoco [{label}]: {steps} steps in {elapsed:.2f} s = {steps / elapsed:.1f} steps/s with every "
            f"sensor; RGB renders {per_camera_fps:.0f} frames/s per camera at {size}x{size}"
        )
        out[label] = {"steps_per_s": round(steps / elapsed, 1), "camera_fps": round(per_camera_fps, 1)}
    return out


def bench_eval(trials: int, max_steps: int) -> dict:
    """Tiny SmolVLA trained briefly on MuJoCo demos (sensor=all), then the whole evaluation timed."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from omnivla.data.configured import compose_run_config
    from omnivla.eval.evaluate import evaluate
    from omnivla.training.entry import eval_config
    from omnivla.training.train import train

    work = Path(tempfile.mkdtemp(prefix="bench_eval_"))
    overrides = [
        "data=mujoco",
        "sensor=all",
        f"data.dir={work / 'data'}",
        "data.episodes_per_task=2",
        "data.episode_length=30",
        "data.image_size=[64,64]",
        "train.max_steps=5",
        "train.batch_size=2",
        "logger=csv",
        f"eval={{task: all, trials: {trials}, videos: 0, sim: mujoco, max_steps: {max_steps}}}",
    ]
    cfg = compose_run_config(overrides, work / "run")
    train(cfg, work / "run")
    eval_cfg = eval_config(cfg, work / "run")  # conf/evaluate.yaml + cfg.eval, as a training job's
    start = time.perf_counter()
    evaluate(eval_cfg, work / "eval")
    elapsed = time.perf_counter() - start
    per_trial = elapsed / (3 * trials)
    print(
        f"evaluation: 3 tasks x {trials} trials x {max_steps} steps in {elapsed:.1f} s ({per_trial:.2f} s a "
        f"trial; 25 x 3 would take {per_trial * 75 / 60:.1f} min; goal <= 10 min on 2 cores)"
    )
    return {"trials": trials, "seconds": round(elapsed, 1), "minutes_for_25x3": round(per_trial * 75 / 60, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sim", choices=("tabletop", "mujoco"), default="tabletop")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per task")
    parser.add_argument("--size", type=int, default=None, help="square image size (64 tabletop, 256 mujoco)")
    parser.add_argument("--sensors", default=",".join(SENSOR_NAMES))
    parser.add_argument("--eval", action="store_true", help="time a closed-loop evaluation (mujoco)")
    parser.add_argument("--trials", type=int, default=25)
    parser.add_argument("--max-steps", type=int, default=80)
    args = parser.parse_args()
    names = [n for n in args.sensors.split(",") if n]
    if args.sim == "tabletop":
        result = {"bench": "sim", "sim": "tabletop", **bench_tabletop(args.episodes, args.size or 64, names)}
    else:
        result = {"bench": "sim", "sim": "mujoco", **bench_mujoco(args.episodes, args.size or 256, names)}
        if args.eval:
            result["eval"] = bench_eval(args.trials, args.max_steps)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
