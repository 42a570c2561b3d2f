"""Does the tiny flow-matching expert learn to choose among candidates it cannot tell apart? A one-minute toy.

VLA-RGB on the benchmark averages the 2-3 identical cans instead of going to one of them (docs/RESULTS.md,
"VLA-RGB: what was tried"). This reproduces that away from the simulator: 64x64 images with two blobs at
random places (at least 0.5 apart on a [-1, 1] square), fresh scenes every batch, and an action chunk that
goes to

- ``choice``: either blob at random, both drawn alike (VLA-RGB: the demonstrations' can is hidden from it);
- ``marked``: the one drawn in another colour (OmniVLA: the sensor-masked image marks it);
- ``mean``: the midpoint of the two (one answer, a function of both blobs).

The policy is the backbone's tiny random architecture (``conf/backbone/<name>.yaml``'s ``tiny`` sizes) with
lerobot's flow-matching loss. After training it samples ``--samples`` chunks per held-out scene and prints
how many land within 0.15 of a blob, the median distance to the nearest blob and to the midpoint, and how
often samples of one scene go to different blobs; then one JSON line. A policy that chooses lands on a blob
(and, for ``choice``, on either); one that averages lands between them. ``--train-scenes N`` trains on a
fixed pool of N scenes instead, each goal drawn once, as 100 demonstrations fix theirs::

    python bench/mixture.py --target choice --steps 1500
    python bench/mixture.py --target marked --set time_sampling_beta_alpha=1 --set time_sampling_beta_beta=3
    python bench/mixture.py --target choice --train-scenes 100 --set noise_samples_per_observation=8
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
import yaml
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ("choice", "marked", "mean")
BLOB_RADIUS, MIN_APART, LANDED = 0.12, 0.5, 0.15
BACKGROUND, DRAWN, MARKED = (0.45, 0.45, 0.45), (0.9, 0.1, 0.1), (0.1, 0.1, 0.9)


def scenes(n: int, target: str, generator: torch.Generator, size: int = 64):
    """Images (n, 3, size, size), blob centres (n, 2, 2) and the chunk's goal (n, 2); blob 0 is the one
    ``marked`` draws in its own colour and goes to."""
    pos = torch.rand(n, 2, 2, generator=generator) * 1.6 - 0.8
    while (close := (pos[:, 0] - pos[:, 1]).norm(dim=-1) < MIN_APART).any():
        pos[close] = torch.rand(int(close.sum()), 2, 2, generator=generator) * 1.6 - 0.8
    yy, xx = torch.meshgrid(torch.linspace(-1, 1, size), torch.linspace(-1, 1, size), indexing="ij")
    images = torch.tensor(BACKGROUND)[None, :, None, None].repeat(n, 1, size, size)
    for k in range(2):
        inside = (xx - pos[:, k, 0, None, None]) ** 2 + (yy - pos[:, k, 1, None, None]) ** 2 < BLOB_RADIUS**2
        colour = torch.tensor(MARKED if target == "marked" and k == 0 else DRAWN)[None, :, None, None]
        images = torch.where(inside[:, None], colour, images)
    if target == "mean":
        return images, pos, pos.mean(dim=1)
    pick = torch.randint(0, 2, (n,), generator=generator) if target == "choice" else torch.zeros(n, dtype=int)
    return images, pos, pos[torch.arange(n), pick]


def training_batches(target: str, batch: int, train_scenes: int, generator: torch.Generator, steps: int):
    """``steps`` batches of (images, goal): fresh scenes each time (``train_scenes`` 0), or drawn from one
    pool of ``train_scenes`` scenes whose goals were drawn once, as a dataset's demonstrations fix theirs."""
    pool = scenes(train_scenes, target, generator) if train_scenes else None
    for _ in range(steps):
        if pool is None:
            images, _, goal = scenes(batch, target, generator)
        else:
            pick = torch.randint(0, train_scenes, (batch,), generator=generator)
            images, goal = pool[0][pick], pool[2][pick]
        yield images, goal


def landing(ends: torch.Tensor, pos: torch.Tensor) -> dict[str, float]:
    """``ends`` (samples, n, 2) against blob centres ``pos`` (n, 2, 2): the fraction within ``LANDED`` of a
    blob, median distances to the nearest blob and to the midpoint, the fraction of samples whose nearest
    blob differs from the first sample's, and the fraction whose nearest blob is blob 0."""
    to_nearest, nearest = (ends[:, :, None] - pos[None]).norm(dim=-1).min(dim=-1)  # (samples, n) each
    return {
        "landed": float((to_nearest < LANDED).float().mean()),
        "to_nearest": float(to_nearest.median()),
        "to_midpoint": float((ends - pos.mean(dim=1)[None]).norm(dim=-1).median()),
        "samples_disagree": float((nearest != nearest[:1]).float().mean()),
        "blob0": float((nearest == 0).float().mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--target", default="choice", choices=TARGETS)
    parser.add_argument("--backbone", default="smolvla", choices=["smolvla", "pi0"])
    parser.add_argument("--steps", type=int, default=1500, help="training steps (the main job's: 1500)")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--chunk", type=int, default=5, help="actions per chunk, all to the goal")
    parser.add_argument(
        "--train-scenes",
        type=int,
        default=0,
        help="a fixed pool of this many training scenes, each with its one drawn goal, as a dataset of "
        "demonstrations is (0: fresh scenes every batch)",
    )
    parser.add_argument("--scenes", type=int, default=50, help="held-out scenes")
    parser.add_argument("--samples", type=int, default=4, help="chunks sampled per scene")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="policy config field"
    )
    parser.add_argument("--assets", default=str(ROOT / "data" / "models"), help="where the tiny VLM is built")
    args = parser.parse_args()
    if args.train_scenes < 0:
        parser.error(f"--train-scenes must be >= 0, got {args.train_scenes}")
    fields = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set takes FIELD=VALUE, got {item!r}")
        fields[key] = yaml.safe_load(value)  # 1 -> int, 1.5 -> float, true -> bool

    from omnivla.backbones.testing import batch, make_tiny  # after the arguments: lerobot takes seconds

    torch.manual_seed(args.seed)
    tiny = dict(OmegaConf.load(ROOT / "conf" / "backbone" / f"{args.backbone}.yaml").get("tiny") or {})
    _, policy, pre, _ = make_tiny(
        args.backbone,
        [],
        Path(args.assets),
        tiny=tiny,
        chunk_size=args.chunk,
        n_action_steps=args.chunk,
        **fields,
    )
    task = batch(["observation.images.top"], batch_size=1)["task"]
    optimizer = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=args.lr)
    generator = torch.Generator().manual_seed(args.seed)
    start = time.perf_counter()
    policy.train()
    for images, goal in training_batches(args.target, args.batch, args.train_scenes, generator, args.steps):
        action = torch.cat([goal, torch.zeros(args.batch, 2)], dim=-1)[:, None].repeat(1, args.chunk, 1)
        observation = {"observation.images.top": images, "observation.state": torch.zeros(args.batch, 4)}
        loss, _ = policy.forward(pre({**observation, "task": task * args.batch, "action": action}))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    images, pos, _ = scenes(args.scenes, args.target, torch.Generator().manual_seed(10_000 + args.seed))
    observation = {"observation.images.top": images, "observation.state": torch.zeros(args.scenes, 4)}
    ends = []
    for sample in range(args.samples):
        torch.manual_seed(sample)
        with torch.no_grad():
            chunk = policy.predict_action_chunk(pre({**observation, "task": task * args.scenes}))
        ends.append(chunk[:, :, :2].mean(dim=1))
    result = landing(torch.stack(ends), pos)
    seconds = round(time.perf_counter() - start, 1)
    print(
        f"{args.backbone} {args.target}, {args.steps} steps: {result['landed']:.0%} of samples on a blob, "
        f"{result['to_nearest']:.2f} from the nearest, {result['to_midpoint']:.2f} from the midpoint, "
        f"{result['samples_disagree']:.0%} disagree with their scene's first ({seconds:.0f} s)"
    )
    print(
        json.dumps(
            {
                "target": args.target,
                "backbone": args.backbone,
                "steps": args.steps,
                "train_scenes": args.train_scenes,
                **result,
                "set": fields,
                "seconds": seconds,
            }
        )
    )


if __name__ == "__main__":
    main()
