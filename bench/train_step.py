"""Training-step time of OmniVLA (one sensor, masked) against vanilla lerobot SmolVLA fed the same images.

Vanilla gets the sensor image as an extra camera (same image count, same tiny VLM, same batch); the ratio
shows what a sensor costs over a camera (target <= 1.1). Prints figures and one JSON line.
Usage: python bench/train_step.py [--steps 20] [--batch 8] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from omnivla.backbones.testing import batch, make_tiny, vanilla_smolvla  # noqa: E402

SENSOR = "observation.images.thermal"
CAMERA = "observation.images.top"


def time_steps(policy, pre, b, steps: int, warmup: int = 3) -> list[float]:
    policy.train()
    opt = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=1e-4)
    processed = pre(dict(b))
    times = []
    for i in range(warmup + steps):
        start = time.perf_counter()
        loss, _ = policy.forward(dict(processed))
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if i >= warmup:
            times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    assets = Path(tempfile.mkdtemp(prefix="omnivla-bench-"))

    torch.manual_seed(0)
    _, omni, omni_pre, _ = make_tiny("smolvla", [SENSOR], assets)
    # Vanilla lerobot SmolVLA, same tiny VLM, same freezing, the sensor image as a second camera.
    torch.manual_seed(0)
    vanilla = vanilla_smolvla(omni, camera_keys=(SENSOR, CAMERA))
    b = batch([SENSOR, CAMERA], batch_size=args.batch)

    # Interleave the two so machine noise hits both alike.
    omni_t, vanilla_t = [], []
    for _ in range(3):
        omni_t += time_steps(omni, omni_pre, b, args.steps // 3 + 1)
        vanilla_t += time_steps(vanilla, omni_pre, b, args.steps // 3 + 1)
    omni_ms = statistics.median(omni_t) * 1e3
    vanilla_ms = statistics.median(vanilla_t) * 1e3
    ratio = omni_ms / vanilla_ms
    print(f"batch {args.batch}, {args.threads} thread(s), tiny SmolVLA, 2 images (1 sensor + 1 camera)")
    print(f"OmniVLA (masked, own projector): {omni_ms:8.2f} ms/step")
    print(f"vanilla lerobot SmolVLA:         {vanilla_ms:8.2f} ms/step")
    print(f"ratio: {ratio:.3f} (target <= 1.1)")
    print(
        json.dumps(
            {
                "bench": "train_step",
                "omnivla_ms": round(omni_ms, 3),
                "vanilla_ms": round(vanilla_ms, 3),
                "ratio": round(ratio, 4),
                "batch": args.batch,
                "threads": args.threads,
            }
        )
    )


if __name__ == "__main__":
    main()
