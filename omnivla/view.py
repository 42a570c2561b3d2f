"""``python -m omnivla.view <train.py overrides> [--episode N] [--save FILE.rrd]``: one episode of the
configured dataset in rerun, frame by frame: the RGB camera, each sensor's calibrated heatmap, its mask and
its sensor-masked image beside it, and the state and action curves, so a person can scrub through what the
policy would see. The images come from the same :class:`SensorPipeline` training uses (phrases asked once per
episode, as precompute asks them). ``--save`` writes a .rrd file (open it with ``rerun FILE.rrd``); without
it the rerun viewer is spawned. Needs the ``viz`` extra (rerun-sdk).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from omnivla.perception.pipeline import SensorPipeline


def log_episode(rr, reader, episode: int, pipeline: SensorPipeline) -> int:
    """Every frame of ``episode`` into the current rerun recording; returns the number of frames."""
    from omnivla.data.precompute import episode_phrases

    pipeline.reset()
    phrases = None
    count = 0
    for index, frame in enumerate(reader.episode(episode)):
        if phrases is None:
            phrases = episode_phrases(pipeline, frame)
        rgb = frame[pipeline.rgb_key]
        (rendered,) = pipeline.render_batch(
            [rgb], [pipeline.raw_frames(frame)], [frame["task"]], [frame], phrases=phrases
        )
        rr.set_time("frame", sequence=index)
        rr.log("camera/rgb", rr.Image(rgb))
        for name in pipeline.sensors:
            rr.log(f"sensors/{name}/heatmap", rr.Image(rendered.raw[name]))
            rr.log(f"sensors/{name}/mask", rr.SegmentationImage(rendered.masks[name].astype(np.uint8)))
            rr.log(f"sensors/{name}/masked", rr.Image(rendered.masked[name]))
        for key in ("observation.state", "action"):
            if key in frame:
                rr.log(key.replace(".", "/"), rr.Scalars(np.asarray(frame[key], dtype=np.float64)))
        count += 1
    rr.log("task", rr.TextDocument(f"{frame['task']}\n\nphrases: {phrases}"), static=True)
    return count


def main(argv: Sequence[str] | None = None) -> Path | None:
    parser = argparse.ArgumentParser(prog="python -m omnivla.view", description=__doc__.split("\n\n")[0])
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument(
        "--save", type=Path, default=None, help="write a .rrd file instead of spawning a viewer"
    )
    args, overrides = parser.parse_known_args(argv)
    try:
        import rerun as rr
    except ImportError as exc:
        raise SystemExit('python -m omnivla.view needs rerun-sdk: pip install -e ".[viz]"') from exc
    from omnivla.data.configured import configured
    from omnivla.data.frames import FrameReader

    run = configured(overrides, preflight=True)
    pipeline, source, dataset = run.pipeline, run.source, run.dataset()
    if not 0 <= args.episode < dataset.meta.total_episodes:
        raise SystemExit(
            f"--episode {args.episode}: the dataset has episodes 0..{dataset.meta.total_episodes - 1}"
        )
    rr.init(f"omnivla/{source.repo_id}/episode_{args.episode}", spawn=args.save is None)
    if args.save is not None:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        rr.save(args.save)
    frames = log_episode(rr, FrameReader(dataset), args.episode, pipeline)
    if args.save is not None:
        rr.disconnect()
        print(f"wrote {frames} frames of episode {args.episode} to {args.save} (open: rerun {args.save})")
    return args.save


if __name__ == "__main__":
    main(sys.argv[1:])
