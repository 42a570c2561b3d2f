"""Does a policy learn? One task, three representations, trained and evaluated in closed loop at CPU scale.

Each representation is one ``python train.py`` job (the same command a user runs, on the same data), with
closed-loop evaluation on held-out placements (seeds from 1000; training uses seeds below 1000) right after
training. Prints success, stage-1 (right object), manipulation (the motion done on whichever candidate was
grasped) and wall time per representation, then one JSON line.

It also prints where the first action chunk goes, open loop from the home pose, at training and at held-out
placements: the median x/y distance (cm) to the expert's, to the nearest candidate, and the spread of chunks
sampled with other flow-matching noise. At the home pose the state is the same in every episode, so only the
images can say where to go: a policy that copies its state, or memorises its training scenes, shows here
first (a grasp needs the gripper within 3.5 cm of the object), and so does one that averages candidates it
cannot tell apart instead of choosing one (far from every candidate, with a small spread)::

    python bench/learning.py --task thermal
    python bench/learning.py --task mmwave --episodes 200 --steps 3000 -- seed=1

Anything after ``--`` is passed to every job as Hydra overrides.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPRESENTATIONS = ("rgb", "raw", "masked")


def train_and_evaluate(rep: str, args: argparse.Namespace, out: Path, extra: list[str]) -> dict:
    run_dir = out / rep
    command = [
        sys.executable,
        str(ROOT / "train.py"),
        f"sensor={args.task}",
        f"representation={rep}",
        f"data.episodes_per_task={args.episodes}",
        f"data.dir={args.data_dir}",
        f"seed={args.seed}",
        f"eval={{task: auto, trials: {args.trials}, seed: {args.eval_seed}, videos: 0, max_steps: null}}",
        "logger=csv",
        f"hydra.run.dir={run_dir}",
        *extra,
    ]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    (out / f"{rep}.log").write_text(done.stdout + done.stderr)
    metrics_file = run_dir / "metrics.json"
    if done.returncode != 0 or not metrics_file.exists():
        tail = (done.stdout + done.stderr).strip().splitlines()[-5:]
        return {"status": "failed", "seconds": round(seconds, 1), "error": "\n".join(tail)}
    metrics = json.loads(metrics_file.read_text())
    task = args.task
    reach = first_chunk_error(run_dir / "policy", task, args)

    def rate(key: str) -> float:
        return float(metrics.get(f"eval/{task}/{key}", float("nan")))

    return {
        "status": "ok",
        "seconds": round(seconds, 1),
        "trials": args.trials,
        "success": rate("success_rate"),
        "stage1": rate("stage1_rate"),
        "manipulation": rate("manipulation_rate"),
        "train_loss": float(metrics.get("train/loss", float("nan"))),
        "first_chunk_cm": reach,
    }


def landing_cm(ends, candidates, expert) -> tuple[list[float], list[float], float]:
    """Samples' x/y ends (k, 2), candidates (c, 2), the expert's x/y (2,), in metres: each sample's distance
    (cm) to the expert and to its nearest candidate, and their spread (mean distance from their mean)."""
    import numpy as np

    to_expert = 100 * np.linalg.norm(ends - expert, axis=1)
    to_nearest = 100 * np.linalg.norm(ends[:, None] - candidates[None], axis=2).min(axis=1)
    spread = 100 * float(np.linalg.norm(ends - ends.mean(axis=0), axis=1).mean())
    return to_expert.tolist(), to_nearest.tolist(), spread


def first_chunk_error(policy_dir: Path, task: str, args: argparse.Namespace, n: int = 20) -> dict:
    """Where the end of the first predicted chunk, from the home pose, lands: ``expert`` is the median x/y
    distance (cm) to where the expert is at that step, ``nearest`` to the nearest candidate, and ``spread``
    the median distance of ``args.samples`` chunks (other flow-matching noise) from their mean; at ``n``
    training placements and ``n`` held-out ones.

    A policy that chooses among candidates it cannot tell apart lands near one of them (small ``nearest``,
    ``spread`` up to the candidates' distance); one that averages them lands between them with a small
    ``spread``."""
    import numpy as np
    import torch

    from omnivla.data.synthetic import SyntheticSpec, episode_seed
    from omnivla.inference import OmniVLAPolicy
    from omnivla.registry import SENSORS
    from omnivla.sim.tabletop import GRIPPABLE, TASKS, TabletopSim

    policy = OmniVLAPolicy.from_pretrained(policy_dir)
    _, h, w = policy.policy.config.input_features[policy.pipeline.rgb_key].shape
    sim = TabletopSim({name: SENSORS.build(name) for name in TASKS}, image_size=(h, w))
    spec = SyntheticSpec(tasks=(task,))  # the data the job trained on: data.seed 0, one task
    train_seeds = [episode_seed(spec, i, task) for i in range(min(n, args.episodes))]
    out = {}
    for split, seeds in (("train", train_seeds), ("heldout", range(args.eval_seed, args.eval_seed + n))):
        expert_cm, nearest_cm, spread_cm = [], [], []
        for seed in seeds:
            live = sim.start(task, seed)
            live.command(live.state)
            candidates = np.array([(o.x, o.y) for o in live.objects if o.name == GRIPPABLE[task]])
            observation = live.observation()  # one observation, sampled with other noise each time
            ends = []
            for sample in range(args.samples):
                torch.manual_seed(sample)
                policy.reset()
                chunk = policy.predict_action_chunk(observation)
                ends.append(chunk[-1, :2])
            expert = sim.expert_trajectory(task, seed)[min(len(chunk), sim.episode_length - 1)]
            to_expert, to_nearest, spread = landing_cm(np.array(ends), candidates, expert[:2])
            expert_cm += to_expert
            nearest_cm += to_nearest
            spread_cm.append(spread)
        out[split] = {
            name: round(float(np.median(values)), 1)
            for name, values in (("expert", expert_cm), ("nearest", nearest_cm), ("spread", spread_cm))
        }
    policy.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="thermal", choices=["thermal", "mmwave", "acoustic"])
    parser.add_argument("--episodes", type=int, default=100, help="demonstrations (the paper: 100)")
    parser.add_argument("--steps", type=int, default=None, help="training steps (default: the preset's)")
    parser.add_argument("--trials", type=int, default=25, help="closed-loop trials per representation")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-seed", type=int, default=1000, help="first placement seed of the trials")
    parser.add_argument(
        "--samples", type=int, default=4, help="first chunks sampled per placement (flow-matching noise)"
    )
    parser.add_argument("--representations", nargs="+", default=list(REPRESENTATIONS))
    parser.add_argument("--data-dir", default=str(ROOT / "data"))
    parser.add_argument("--out", default=None, help="folder for the runs (default: a temporary one)")
    args, extra = parser.parse_known_args()
    extra = [e for e in extra if e != "--"]
    if args.steps is not None:
        extra = [f"train.max_steps={args.steps}", *extra]
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("WANDB_MODE", "offline")
    out = Path(args.out or tempfile.mkdtemp(prefix="omnivla_learning_"))
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"task {args.task}: {args.episodes} demonstrations, {args.trials} trials per representation -> {out}"
    )
    results, total = {}, time.perf_counter()
    for rep in args.representations:
        res = train_and_evaluate(rep, args, out, extra)
        results[rep] = res
        if res["status"] == "ok":
            reach = res["first_chunk_cm"]
            print(
                f"{rep:>7}: success {res['success']:.0%}  stage 1 {res['stage1']:.0%}  manipulation "
                f"{res['manipulation']:.0%}  ({res['trials']} trials, {res['seconds']:.0f} s)"
            )
            for split, label in (("train", "training placements"), ("heldout", "held out")):
                cm = reach[split]
                print(
                    f"{'':>9}first chunk ({label}): {cm['expert']:.1f} cm from the expert, "
                    f"{cm['nearest']:.1f} cm from the nearest candidate, spread {cm['spread']:.1f} cm"
                )
        else:
            print(
                f"{rep:>7}: FAILED after {res['seconds']:.0f} s (log: {out / (rep + '.log')})\n{res['error']}"
            )
    seconds = round(time.perf_counter() - total, 1)
    print(f"total {seconds:.0f} s")
    summary = {
        "task": args.task,
        "episodes": args.episodes,
        "trials": args.trials,
        "success": {r: v.get("success") for r, v in results.items()},
        "stage1": {r: v.get("stage1") for r, v in results.items()},
        "manipulation": {r: v.get("manipulation") for r, v in results.items()},
        "first_chunk_cm": {r: v.get("first_chunk_cm") for r, v in results.items()},
        "status": {r: v["status"] for r, v in results.items()},
        "seconds": seconds,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
