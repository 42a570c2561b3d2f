"""Add raw sensor streams to a recorded LeRobotDataset: the recording format OmniVLA trains on.

A dataset with sensors carries, besides its cameras, ``observation.state``, ``action`` and ``task``, one
stream per sensor (the raw formats of docs/ARCHITECTURE.md, stored through ``SensorPlugin.to_storage``):

=====================================  =======  ======================================================
key                                    dtype    shape
=====================================  =======  ======================================================
``observation.sensors.thermal``        float32  (rows, cols) in °C, e.g. (24, 32) MLX90640, (120, 160)
``observation.sensors.acoustic``       float32  (n_samples, n_mics) at the sensor's ``sample_rate``
``observation.sensors.mmwave``         float32  (n_tx, n_rx, n_chirps, n_samples, 2): complex ADC as
                                                a trailing (real, imag) axis
=====================================  =======  ======================================================

Recorded separately (a sensor logger next to lerobot's recorder), the frames arrive as one ``.npz`` per
control step: ``<sensors_dir>/episode_000000/frame_000000.npz`` with one array per sensor name in its native
format (thermal °C float, mmWave complex64, audio float32). ``python -m omnivla.data.convert --repo-id ID
--root DIR --sensors-dir DIR --out DIR [sensor=all]`` merges them with the existing LeRobotDataset of the same
episodes into one dataset, every original stream kept; the counts, keys and shapes are checked first and an
error names the file, key and expected shape. The output is written aside and renamed when complete.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from omnivla.data.frames import FrameReader
from omnivla.data.precompute import copied_features, source_row
from omnivla.files import write_aside
from omnivla.sensors.base import SensorPlugin

log = logging.getLogger(__name__)


class SensorFilesError(ValueError):
    """The per-frame sensor files do not match the dataset (counts, keys, shapes)."""


def episode_files(sensors_dir: Path, n_episodes: int, lengths: Sequence[int]) -> list[list[Path]]:
    """The sorted frame files of each episode, checked against the dataset's episode lengths."""
    if not sensors_dir.is_dir():
        raise SensorFilesError(f"sensor folder {sensors_dir} does not exist")
    folders = sorted(p for p in sensors_dir.iterdir() if p.is_dir() and p.name.startswith("episode_"))
    if len(folders) != n_episodes:
        raise SensorFilesError(
            f"{sensors_dir} has {len(folders)} episode_* folders, the dataset {n_episodes} episodes"
        )
    out = []
    for folder, length in zip(folders, lengths, strict=True):
        files = sorted(folder.glob("frame_*.npz"))
        if len(files) != length:
            raise SensorFilesError(
                f"{folder} has {len(files)} frame_*.npz files, the episode {length} frames"
            )
        out.append(files)
    return out


def load_frame(path: Path, sensors: Mapping[str, SensorPlugin]) -> dict[str, np.ndarray]:
    """Stored (float32) raw frames of ``path``, keyed by dataset stream; errors name the file and key."""
    try:
        data = np.load(path)
    except Exception as exc:
        raise SensorFilesError(f"cannot read {path}: {exc}") from exc
    with data:
        out = {}
        for name, sensor in sensors.items():
            if name not in data.files:
                raise SensorFilesError(
                    f"{path} has no array '{name}' (it has: {', '.join(data.files) or 'none'})"
                )
            stored = sensor.to_storage(data[name])
            expected = tuple(sensor.raw_spec().shape)
            if stored.shape != expected:
                raise SensorFilesError(
                    f"{path}: array '{name}' has shape {data[name].shape} ({stored.shape} stored), "
                    f"sensor '{name}' expects {expected} stored"
                )
            out[sensor.raw_key] = stored.astype(np.float32)
    return out


def add_sensor_streams(
    repo_id: str,
    root: str | Path | None,
    sensors_dir: str | Path,
    sensors: Mapping[str, SensorPlugin],
    out_root: str | Path,
    out_repo_id: str | None = None,
) -> Path:
    """Existing LeRobotDataset + per-frame sensor files -> a new dataset at ``out_root`` with both."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    src = LeRobotDataset(repo_id, root=root)
    reader = FrameReader(src)
    n = src.meta.total_episodes
    lengths = [end - start for start, end in map(reader.episode_range, range(n))]
    files = episode_files(Path(sensors_dir), n, lengths)
    for name, sensor in sensors.items():
        if sensor.raw_key in src.meta.features:
            raise SensorFilesError(f"dataset '{repo_id}' already has the stream '{sensor.raw_key}' ({name})")
    load_frame(files[0][0], sensors)  # the first file is checked before anything is written
    copied = copied_features(src.meta.features)
    features = copied | {sensor.raw_key: sensor.raw_spec().feature() for sensor in sensors.values()}

    def write(tmp: Path) -> None:
        out = LeRobotDataset.create(
            repo_id=out_repo_id or f"{repo_id}_sensors",
            fps=src.meta.fps,
            features=features,
            root=tmp,
            robot_type=src.meta.robot_type,
            use_videos=bool(src.meta.video_keys),
        )
        for ep in tqdm(range(n), desc="add sensor streams", unit="ep"):
            for frame, path in zip(reader.episode(ep), files[ep], strict=True):
                out.add_frame(source_row(frame, copied) | load_frame(path, sensors) | {"task": frame["task"]})
            out.save_episode()
        out.finalize()

    return write_aside(Path(out_root), write)


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description="Add per-frame sensor .npz files to a LeRobotDataset")
    parser.add_argument("--repo-id", required=True)
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--sensors-dir", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--out-repo-id", default=None)
    args, overrides = parser.parse_known_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from omnivla.data.configured import compose_train_config
    from omnivla.registry import SENSORS, build_plugin

    cfg = compose_train_config(overrides)
    sensors = {name: build_plugin(SENSORS, opt, f"sensor.{name}") for name, opt in cfg.sensor.items()}
    path = add_sensor_streams(args.repo_id, args.root, args.sensors_dir, sensors, args.out, args.out_repo_id)
    print(f"dataset with sensor streams: {path}")
    return path


if __name__ == "__main__":
    main(sys.argv[1:])
