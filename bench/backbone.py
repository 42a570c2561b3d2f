"""Backbone cost per representation: parameters, step time, peak memory, ratio against vanilla lerobot.

For rgb / raw / masked x smolvla / pi0 at tiny size on CPU (one sensor): total and trainable parameters,
median training-step time, peak RSS of the process after building and training ours (before vanilla is
built), and the step-time ratio against vanilla lerobot with the same number of images (raw/masked: the
sensor image as an extra camera; rgb: the camera alone). raw and masked cost the same in the model (one
image per sensor either way).
Target: ratio <= 1.1. Prints a table and one JSON line. With a GPU: --device cuda, bf16 autocast.
Usage: python bench/backbone.py [--steps 15] [--batch 8]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SENSOR = "observation.images.thermal"
CAMERA = "observation.images.top"


def build(backbone: str, representation: str, vanilla: bool, assets: Path):
    import torch

    from omnivla.backbones.testing import make_tiny

    torch.manual_seed(0)
    images = [CAMERA] if representation == "rgb" else [SENSOR, CAMERA]
    if not vanilla:
        sensors = [] if representation == "rgb" else [SENSOR]
        _, policy, pre, _ = make_tiny(backbone, sensors, assets)
        return policy, pre, images
    # vanilla: every image a camera through the RGB projector, with lerobot's own embed_prefix
    _, policy, pre, _ = make_tiny(backbone, [], assets, camera_keys=tuple(images))
    if backbone == "smolvla":
        from omnivla.backbones.testing import vanilla_smolvla

        policy = vanilla_smolvla(policy, camera_keys=tuple(images))
    else:  # lerobot's Pi0 cannot be built at tiny size; restore its prefix embedding on the tiny model
        from lerobot.policies.pi0.modeling_pi0 import PI0Pytorch

        policy.model.embed_prefix = PI0Pytorch.embed_prefix.__get__(policy.model)
    return policy, pre, images


def _step_times(policy, processed, steps: int, device: str) -> list[float]:
    import torch

    opt = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=1e-4)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        with torch.autocast(device_type=device, dtype=torch.bfloat16, enabled=device == "cuda"):
            loss, _ = policy.forward(dict(processed))
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if device == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return times


def measure(
    backbone: str, representation: str, steps: int, batch_size: int, device: str, threads: int = 1
) -> dict:
    """Ours and vanilla in one process, timed in alternating rounds so machine noise hits both alike."""
    import torch

    from omnivla.backbones.base import parameter_report
    from omnivla.backbones.testing import batch

    torch.set_num_threads(threads)
    assets = Path(tempfile.mkdtemp(prefix="omnivla-bb-"))
    ours, pre, images = build(backbone, representation, False, assets)
    processed = pre(batch(images, batch_size=batch_size))
    processed = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in processed.items()}
    ours.to(device).train()
    _step_times(ours, processed, 3, device)  # warm-up; the peak below is ours alone
    peak = (
        torch.cuda.max_memory_allocated()
        if device == "cuda"
        else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    )
    vanilla, _, _ = build(backbone, representation, True, assets)
    vanilla.to(device).train()
    _step_times(vanilla, processed, 3, device)
    ours_t, vanilla_t = [], []
    for _ in range(5):
        ours_t += _step_times(ours, processed, max(1, steps // 5), device)
        vanilla_t += _step_times(vanilla, processed, max(1, steps // 5), device)
    report = parameter_report(ours)["all"]
    return {
        "step_ms": statistics.median(ours_t) * 1e3,
        "vanilla_step_ms": statistics.median(vanilla_t) * 1e3,
        "peak_mb": peak / 2**20,
        "params_total": report["total"],
        "params_trainable": report["trainable"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=15)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # "backbone,representation": the subprocess
    args = parser.parse_args()
    if args.one:
        backbone, representation = args.one.split(",")
        print(json.dumps(measure(backbone, representation, args.steps, args.batch, args.device)))
        return

    def run(backbone: str, representation: str) -> dict:  # one process each: its own peak memory
        flags = ["--steps", str(args.steps), "--batch", str(args.batch), "--device", args.device]
        cmd = [sys.executable, __file__, "--one", f"{backbone},{representation}", *flags]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    rows = []
    print(f"tiny backbones, batch {args.batch}, {args.device}, 1 thread, median of {args.steps} steps")
    header = ("backbone", "repr", "params", "trainable", "step ms", "vanilla", "ratio", "peak MB")
    print("{:<8} {:<7} {:>9} {:>10} {:>8} {:>8} {:>6} {:>8}".format(*header))
    for backbone in ("smolvla", "pi0"):
        for representation in ("rgb", "raw", "masked"):
            r = run(backbone, representation)
            r |= {"backbone": backbone, "representation": representation}
            r["ratio"] = r["step_ms"] / r["vanilla_step_ms"]
            rows.append(r)
            print(
                f"{backbone:<8} {representation:<7} {r['params_total']:>9,} {r['params_trainable']:>10,} "
                f"{r['step_ms']:>8.2f} {r['vanilla_step_ms']:>8.2f} {r['ratio']:>6.3f} {r['peak_mb']:>8.0f}"
            )
    worst = max(r["ratio"] for r in rows)
    print(f"worst ratio {worst:.3f} (target <= 1.1)")
    rounded = [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    print(
        json.dumps(
            {"bench": "backbone", "device": args.device, "worst_ratio": round(worst, 4), "rows": rounded}
        )
    )


if __name__ == "__main__":
    main()
