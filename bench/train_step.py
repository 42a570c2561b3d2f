"""Training-step time of OmniVLA (one sensor, masked) against vanilla lerobot SmolVLA fed the same images.

Vanilla gets the sensor image as an extra camera (same image count, same tiny VLM, same batch); the ratio
shows what a sensor costs over a camera (target <= 1.1). The SmolVLA / masked row of ``bench/backbone.py``,
on its own. Prints figures and one JSON line.
Usage: python bench/train_step.py [--steps 20] [--batch 8] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from backbone import measure  # noqa: E402  (sets HF_HUB_OFFLINE and the repo path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    r = measure("smolvla", "masked", args.steps, args.batch, "cpu", threads=args.threads)
    omni_ms, vanilla_ms = r["step_ms"], r["vanilla_step_ms"]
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
