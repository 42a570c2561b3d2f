"""A dataset any lerobot policy trains on as it is: the cameras, one ordinary camera feature per sensor with
OmniVLA's image for the representation (``observation.images.<sensor>``: sensor-masked for ``masked``, the
calibrated sensor image for ``raw``, none for ``rgb``), the state and the action; no raw sensor streams and no
label maps.

lerobot's ``dataset_to_policy_features`` takes every non-image ``observation.*`` feature as a state input,
so on OmniVLA's own datasets ``lerobot-train`` feeds the raw radar cube, the microphone samples and the label
map to the policy as state, and loading them dominates each step. This view leaves them out:

``python -m omnivla.data.lerobot_view <train.py overrides> [--out DIR] [--images]`` precomputes the sensor
images (reusing a complete precomputed dataset, :mod:`omnivla.data.precompute`), then writes the view aside
(``<out>.partial``, renamed when complete); then ``lerobot-train --dataset.repo_id=<printed>
--dataset.root=<out> --policy.type=act|diffusion|smolvla ...``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from omnivla.data.frames import FrameReader
from omnivla.files import write_aside
from omnivla.perception.pipeline import IMAGE_KEY_PREFIX
from omnivla.perception.samples import SAMPLE_ONLY_PREFIXES, precomputed_key

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LerobotView:
    root: Path
    repo_id: str
    features: dict
    frames: int


def view_features(source_features: dict, sensors: Sequence[str], mode: str) -> tuple[dict, dict[str, str]]:
    """(features of the view, view key -> source key): every source feature but the sample-only streams and
    lerobot's own columns, plus one camera per sensor read from its precomputed image."""
    from omnivla.data.frames import AUTO_COLUMNS

    kept = {
        k: dict(v)
        for k, v in source_features.items()
        if k not in AUTO_COLUMNS and not k.startswith(SAMPLE_ONLY_PREFIXES)
    }
    mapping = {k: k for k in kept}
    if mode != "rgb":
        for name in sensors:
            source = precomputed_key(name, mode)
            if source not in source_features:
                raise KeyError(
                    f"the dataset has no '{source}' (precompute it first: omnivla.data.precompute)"
                )
            key = IMAGE_KEY_PREFIX + name
            if key in kept:
                raise ValueError(
                    f"the dataset already has a camera '{key}'; the sensor image would replace it"
                )
            kept[key] = dict(source_features[source])
            mapping[key] = source
    return kept, mapping


def write_view(
    dataset, sensors: Sequence[str], mode: str, out: str | Path, repo_id: str, videos: bool = True
) -> LerobotView:
    """``dataset`` (a LeRobotDataset, precomputed unless ``mode='rgb'``) -> the lean view at ``out``."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = Path(out)
    features, mapping = view_features(dataset.meta.features, sensors, mode)
    if (out / "meta" / "info.json").is_file():
        log.info("%s is complete; reusing it (delete it to write it again)", out)
        return LerobotView(out, repo_id, features, len(dataset))
    for ft in features.values():
        if ft["dtype"] in ("image", "video"):
            ft["dtype"] = "video" if videos else "image"
    reader = FrameReader(dataset)

    def write(tmp: Path) -> None:
        view = LeRobotDataset.create(
            repo_id=repo_id,
            fps=dataset.meta.fps,
            features=features,
            root=tmp,
            robot_type=dataset.meta.robot_type,
            use_videos=videos,
        )
        for ep in tqdm(range(dataset.meta.total_episodes), desc="lerobot view", unit="ep"):
            for frame in reader.episode(ep):
                row = {key: _value(frame[source], features[key]) for key, source in mapping.items()}
                view.add_frame(row | {"task": frame["task"]})
            view.save_episode()
        view.finalize()

    write_aside(out, write)
    return LerobotView(out, repo_id, features, len(dataset))


def _value(value, feature: dict):
    return value if feature["dtype"] in ("image", "video") else np.asarray(value).astype(feature["dtype"])


def main(argv: Sequence[str] | None = None) -> LerobotView:
    parser = argparse.ArgumentParser(
        prog="python -m omnivla.data.lerobot_view", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: next to the source)")
    parser.add_argument("--images", action="store_true", help="store PNG image features instead of videos")
    parser.add_argument("--batch-size", type=int, default=8, help="precompute batch size")
    args, overrides = parser.parse_known_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from omnivla.data.configured import configured
    from omnivla.data.precompute import precompute

    run = configured(overrides)
    pipeline, source = run.pipeline, run.source
    source_root = Path(run.dataset().root)
    mode = pipeline.mode
    if mode == "rgb":
        repo_id, root, tag = source.repo_id, source_root, "rgb"
    else:
        result = precompute(source.repo_id, source_root, pipeline, None, not args.images, args.batch_size)
        repo_id, root, tag = result.repo_id, result.root, f"{mode}_{result.fingerprint}"
    out = args.out or source_root.with_name(f"{source_root.name}_lerobot_{tag}")
    view_id = f"{source.repo_id}_lerobot_{tag}"
    dataset = LeRobotDataset(repo_id, root=root)
    view = write_view(dataset, list(pipeline.sensors), mode, out, view_id, videos=not args.images)
    cameras = [k for k, ft in view.features.items() if ft["dtype"] in ("image", "video")]
    print(f"wrote {view.frames} frames to {view.root} (cameras: {', '.join(cameras)})")
    print(
        f"train any lerobot policy on it: lerobot-train --dataset.repo_id={view_id} "
        f"--dataset.root={view.root}"
    )
    return view


if __name__ == "__main__":
    main(sys.argv[1:])
