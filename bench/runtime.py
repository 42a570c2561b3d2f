"""The real-time loop (omnivla/deploy.py) on the simulated tabletop robot with the tiny OmniVLA policy:
per-stage p50/p99 (observation read, the sensor pipeline's steps, the policy, the whole tick), the achieved
rate at ``--rate`` (goal: at least 30 Hz on 2 CPU cores) and the missed deadlines at the paper's 15 Hz (goal:
fewer than 1%). The next chunk is computed beside the loop, as on the robot.

``python bench/runtime.py [--ticks 300] [--rate 30] [--rtc] [--denoising-steps N]`` (``--rtc``: lerobot's
real-time chunking, whose guided sampling costs a backward pass per denoising step; ``--denoising-steps``:
the flow-matching steps per chunk, the tiny recipe's 4 unless given). Prints figures and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np


def tiny_policy(work: Path, denoising_steps: int | None = None):
    """A tiny OmniVLA policy (thermal, masked, the oracle segmenter), built and exported as training does."""
    from omnivla.data.configured import compose_run_config
    from omnivla.inference import OmniVLAPolicy
    from omnivla.training.callbacks import export_policy
    from omnivla.training.train import build

    overrides = [
        f"data.dir={work / 'data'}",
        "data.episodes_per_task=2",
        "data.episode_length=12",
        "logger=csv",
    ]
    module, _ = build(compose_run_config(overrides, work / "run"))
    folder = export_policy(module, work / "run" / "policy")
    return OmniVLAPolicy.from_pretrained(folder, denoising_steps=denoising_steps)


def run_loop(policy, rate: float, ticks: int) -> dict:
    from omnivla.deploy import ControlLoop, SafetyLimits, SimulatedRobot, summary
    from omnivla.registry import SENSORS
    from omnivla.sim.tabletop import INSTRUCTIONS, TabletopSim

    sim = TabletopSim(
        {n: SENSORS.build(n) for n in ("thermal", "mmwave", "acoustic")}, episode_length=ticks + 2
    )
    low, high = sim.action_bounds()
    limits = SafetyLimits(low, high, max_step=np.array([0.05, 0.05, 0.05, 1.0]))
    robot = SimulatedRobot(sim, "thermal", seed=0)
    report = ControlLoop(policy, robot, limits, rate_hz=rate, max_missed=10**9).run(
        INSTRUCTIONS["thermal"], ticks
    )
    return summary(report, rate)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--rtc", action="store_true", help="lerobot's real-time chunking")
    parser.add_argument("--denoising-steps", type=int, default=None, help="flow-matching steps per chunk")
    args = parser.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from omnivla.inference import denoising_steps_of

    policy = tiny_policy(Path(tempfile.mkdtemp(prefix="bench_runtime_")), args.denoising_steps)
    if args.rtc:
        policy.enable_rtc()
    results = {}
    for rate in (args.rate, 15.0):
        stats = run_loop(policy, rate, args.ticks)
        results[f"{rate:g}hz"] = stats
        stages = ", ".join(f"{k} {v['p50_ms']:.1f}/{v['p99_ms']:.1f}" for k, v in stats["stages"].items())
        print(
            f"{rate:g} Hz target: achieved {stats['achieved_hz']:.1f} Hz, {stats['missed_pct']:.1f}% "
            f"deadlines missed ({stats['ticks']} ticks, {stats['chunks']} chunks, delay max "
            f"{stats['chunk_delay_ticks']['max']} ticks{', RTC' if stats['rtc'] else ''}); tick p50/p99 "
            f"{stats['tick']['p50_ms']:.1f}/{stats['tick']['p99_ms']:.1f} ms, read "
            f"{stats['read']['p50_ms']:.1f}/{stats['read']['p99_ms']:.1f} ms; per chunk (p50/p99 ms): "
            f"{stages}"
        )
    steps = denoising_steps_of(policy.policy)
    print(
        json.dumps(
            {
                "bench": "runtime",
                "rtc": args.rtc,
                "denoising_steps": steps,
                "cpu_threads": os.cpu_count(),
                **results,
            }
        )
    )


if __name__ == "__main__":
    main()
