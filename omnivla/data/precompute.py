"""Precompute sensor images once: LeRobotDataset with raw sensor streams -> the same dataset plus
``observation.precomputed.<sensor>.raw`` and ``.masked`` image (or video) features, so training on real data
never runs SAM.

``python -m omnivla.data.precompute data=lerobot data.repo_id=user/set data.root=DIR segmenter=grounded_sam2
prompter=openai [--out DIR] [--images] [--batch-size 8] [--episodes 0,1,2]``: the overrides are those of
``train.py`` (conf/train.yaml's groups), so the images are exactly those training would compute.

Safety: the output folder is keyed by :meth:`SensorPipeline.fingerprint` (every setting that changes the
pixels), so a stale cache is never used. Each episode is written aside into ``<out>.parts/<ep>.partial`` and
renamed when complete; an interrupted run resumes with the episodes not yet done. The parts are merged into
``<out>.partial``, which becomes ``<out>`` only at the very end: readers never see a half-written dataset.
"""

from __future__ import annotations

import argparse
import errno
import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from omnivla.data.frames import AUTO_COLUMNS, FrameReader
from omnivla.data.precomputed import MANIFEST, PrecomputeError, read_manifest
from omnivla.files import exclusive, write_aside
from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.samples import PRECOMPUTED_PREFIX, precomputed_key

log = logging.getLogger(__name__)

REPRESENTATIONS = ("raw", "masked")


@dataclass
class PrecomputeResult:
    root: Path
    repo_id: str
    fingerprint: str
    frames: int
    seconds: float
    resumed_episodes: int

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def episode_phrases(pipeline: SensorPipeline, first_frame: dict) -> dict[str, list[str]]:
    """The prompter's phrases per sensor, asked once at an episode's first frame and used for all its frames:
    a VLM is called a few times per episode, not per frame."""
    rgb, task = first_frame[pipeline.rgb_key], first_frame["task"]
    return {name: list(pipeline.prompter.phrases(task, rgb, name)) for name in pipeline.sensors}


# ---- reading -----------------------------------------------------------------------------------------
def frames_of_episode(dataset, episode: int) -> Iterator[dict[str, Any]]:
    """The episode's frames as NumPy (cameras uint8 HWC); a loop over episodes builds one
    :class:`FrameReader` instead."""
    return FrameReader(dataset).episode(episode)


def copied_features(source_features: dict) -> dict:
    """The source dataset's features a new dataset copies (all but the columns lerobot writes itself)."""
    return {k: dict(v) for k, v in source_features.items() if k not in AUTO_COLUMNS}


def output_features(source_features: dict, sensors: Sequence[str], hw: tuple[int, int], videos: bool) -> dict:
    features = copied_features(source_features)
    for name in sensors:
        for rep in REPRESENTATIONS:
            features[precomputed_key(name, rep)] = {
                "dtype": "video" if videos else "image",
                "shape": (hw[0], hw[1], 3),
                "names": ["height", "width", "channels"],
            }
    return features


# ---- writing -----------------------------------------------------------------------------------------
def source_row(frame: dict, features: dict) -> dict:
    """``frame``'s values of ``features`` as ``add_frame`` takes them: images as read, arrays in the
    feature's dtype."""
    return {
        key: frame[key] if ft["dtype"] in ("image", "video") else np.asarray(frame[key]).astype(ft["dtype"])
        for key, ft in features.items()
    }


def compute_episode(
    reader: FrameReader,
    episode: int,
    pipeline: SensorPipeline,
    part: Path,
    batch_size: int,
    bar: tqdm | None = None,
) -> None:
    """One episode's sensor images -> ``part`` (.npz, written aside then renamed: never half-visible)."""
    pipeline.reset()
    images: dict[str, list[np.ndarray]] = {}
    phrases: dict[str, list[str]] | None = None
    batch: list[dict] = []
    for frame in reader.episode(episode):
        if phrases is None:
            phrases = episode_phrases(pipeline, frame)
        batch.append(frame)
        if len(batch) == batch_size:
            _render_into(pipeline, batch, images, phrases)
            batch = []
            if bar is not None:
                bar.update(batch_size)
    if batch:
        _render_into(pipeline, batch, images, phrases)
        if bar is not None:
            bar.update(len(batch))
    arrays = {key: np.stack(v) for key, v in images.items()}
    arrays["phrases.json"] = np.frombuffer(json.dumps(phrases or {}).encode(), dtype=np.uint8)
    tmp = part.with_suffix(f".{os.getpid()}.partial")  # another job on the same episode writes its own
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
    except BaseException:
        tmp.unlink(missing_ok=True)  # never leave half an episode behind (a rerun would also skip it)
        raise
    tmp.replace(part)


def _render_into(
    pipeline: SensorPipeline, frames: list[dict], images: dict[str, list[np.ndarray]], phrases: dict
) -> None:
    rgbs = [f[pipeline.rgb_key] for f in frames]
    raws = [pipeline.raw_frames(f) for f in frames]
    for r in pipeline.render_batch(rgbs, raws, [f["task"] for f in frames], frames, phrases=phrases):
        for name in pipeline.sensors:
            images.setdefault(precomputed_key(name, "raw"), []).append(r.raw[name])
            images.setdefault(precomputed_key(name, "masked"), []).append(r.masked[name])


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (its partial episode is still being written)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def load_part(part: Path) -> tuple[dict[str, np.ndarray], dict[str, list[str]]]:
    with np.load(part) as data:
        arrays = {k: data[k] for k in data.files if k != "phrases.json"}
        phrases = json.loads(data["phrases.json"].tobytes().decode())
    return arrays, phrases


def assemble(
    reader: FrameReader, features: dict, parts: dict[int, Path], root: Path, repo_id: str, videos: bool
) -> list:
    """Source frames + precomputed images -> one LeRobotDataset at ``root``; phrases per episode."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = LeRobotDataset.create(
        repo_id=repo_id,
        fps=reader.meta.fps,
        features=features,
        root=root,
        robot_type=reader.meta.robot_type,
        use_videos=videos,
    )
    copied = {k: ft for k, ft in features.items() if not k.startswith(PRECOMPUTED_PREFIX)}
    records = []
    for ep, part in tqdm(parts.items(), desc="write dataset", unit="ep"):
        arrays, phrases = load_part(part)
        for i, frame in enumerate(reader.episode(ep)):
            out.add_frame(
                source_row(frame, copied) | {k: v[i] for k, v in arrays.items()} | {"task": frame["task"]}
            )
        out.save_episode()
        records.append({"source_episode": ep, "phrases": phrases})
    out.finalize()
    return records


def default_output(source_root: Path, fingerprint: str) -> Path:
    return source_root.with_name(f"{source_root.name}_omnivla_{fingerprint}")


def precompute(
    source_repo_id: str,
    source_root: str | Path | None,
    pipeline: SensorPipeline,
    out_root: str | Path | None = None,
    videos: bool = True,
    batch_size: int = 8,
    episodes: Sequence[int] | None = None,
    progress: bool = True,
    shard: tuple[int, int] | None = None,
) -> PrecomputeResult:
    """Write (or reuse) the precomputed dataset of ``source`` for ``pipeline``; resumes interrupted runs.

    ``shard=(k, n)``: only the episodes ``e`` with ``e % n == k`` are computed (into the shared
    ``<out>.parts``) and nothing is published, so n jobs (one GPU each, e.g. a SLURM array) share the work;
    a run without ``shard`` then computes whatever is missing and publishes the one dataset."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from omnivla.data.streams import MissingStreamError, check_streams

    fingerprint = pipeline.fingerprint()
    dataset = LeRobotDataset(source_repo_id, root=source_root)
    src_root = Path(dataset.root)
    out = Path(out_root) if out_root else default_output(src_root, fingerprint)
    repo_id = f"{source_repo_id}_omnivla_{fingerprint}"
    manifest = read_manifest(out) if (out / "meta" / "info.json").exists() else None
    if manifest is not None:
        if manifest.get("fingerprint") != fingerprint:
            raise PrecomputeError(
                f"{out} holds images precomputed with other settings "
                f"(fingerprint {manifest.get('fingerprint')}, now {fingerprint}); "
                "choose another --out or delete it"
            )
        log.info("precomputed dataset %s is complete; reusing it", out)
        return PrecomputeResult(out, repo_id, fingerprint, 0, 0.0, 0)
    try:  # the same streams training needs (cameras, state, action, raw streams, the oracle's labels)
        check_streams(dataset.meta.features, pipeline, source_repo_id)
    except MissingStreamError as exc:
        raise PrecomputeError(str(exc)) from exc
    pipeline.segmenter.preflight()  # an unreachable model fails now, not after the first episode
    hw = tuple(dataset.meta.features[pipeline.rgb_key]["shape"][:2])
    features = output_features(dataset.meta.features, list(pipeline.sensors), hw, videos)
    episodes = list(range(dataset.meta.total_episodes)) if episodes is None else sorted(set(episodes))
    if shard is not None:
        index, count = shard
        if not 0 <= index < count:
            raise PrecomputeError(f"--shard {index}/{count}: the shard index must be in 0..{count - 1}")
        episodes = [ep for ep in episodes if ep % count == index]
    parts_dir = out.with_name(out.name + ".parts")
    parts_dir.mkdir(parents=True, exist_ok=True)
    stamp = parts_dir / "fingerprint"
    if stamp.exists() and stamp.read_text().strip() != fingerprint:  # --out reused with other settings
        log.warning("%s holds episodes precomputed with other settings; starting over", parts_dir)
        shutil.rmtree(parts_dir)
        parts_dir.mkdir(parents=True)
    stamp.write_text(fingerprint)
    parts = {ep: parts_dir / f"episode_{ep:06d}.npz" for ep in episodes}
    for stale in parts_dir.glob("*.partial"):  # an interrupted job's episode: never read, redone
        if not _alive(int(stale.suffixes[-2].lstrip(".")) if len(stale.suffixes) > 1 else -1):
            stale.unlink(missing_ok=True)
    done = [ep for ep, p in parts.items() if p.exists()]
    todo = [ep for ep in episodes if ep not in done]
    if done:
        log.info("resuming: %d of %d episodes already precomputed in %s", len(done), len(episodes), parts_dir)
    reader = FrameReader(dataset)
    n_frames = sum(end - start for start, end in map(reader.episode_range, todo))
    t0 = time.perf_counter()

    def publish(tmp: Path) -> None:  # the whole dataset, written aside into <out>.partial
        records = assemble(reader, features, parts, tmp, repo_id, videos)
        (tmp / "meta" / MANIFEST).write_text(
            json.dumps(
                {
                    "fingerprint": fingerprint,
                    "source": {"repo_id": source_repo_id, "root": str(src_root)},
                    "settings": pipeline.spec,
                    "keys": {
                        n: {r: precomputed_key(n, r) for r in REPRESENTATIONS} for n in pipeline.sensors
                    },
                    "episodes": {str(new): r for new, r in enumerate(records)},
                    "empty_mask_fallbacks": dict(pipeline.fallback.counts),
                },
                indent=1,
                default=str,
            )
        )

    try:
        with tqdm(total=n_frames, desc="precompute", unit="frame", disable=not progress) as bar:
            for ep in todo:
                compute_episode(reader, ep, pipeline, parts[ep], batch_size, bar)
        seconds = time.perf_counter() - t0
        if shard is not None:
            log.info(
                "shard %d/%d: %d episodes in %s; a run without --shard publishes",
                *shard,
                len(parts),
                parts_dir,
            )
            return PrecomputeResult(out, repo_id, fingerprint, n_frames, seconds, len(done))
        with exclusive(out):  # a job that shares the output waits, then finds the dataset published
            if not (out / "meta" / "info.json").exists():
                write_aside(out, publish)
        shutil.rmtree(parts_dir, ignore_errors=True)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise PrecomputeError(
                f"disk full while precomputing into {out}: nothing was published; free space and rerun the "
                f"same command, it resumes with the episodes not yet in {parts_dir}"
            ) from exc
        raise
    log.info(
        "precomputed %d frames in %.1fs (%.1f frames/s) into %s",
        n_frames,
        seconds,
        n_frames / max(seconds, 1e-9),
        out,
    )
    return PrecomputeResult(out, repo_id, fingerprint, n_frames, seconds, len(done))


# ---- command line ------------------------------------------------------------------------------------
def parse_shard(text: str) -> tuple[int, int]:
    """``"K/N"`` -> (K, N), e.g. ``--shard $SLURM_ARRAY_TASK_ID/8``."""
    try:
        index, count = (int(v) for v in text.split("/"))
    except ValueError as exc:
        raise PrecomputeError(f"--shard must be K/N (e.g. 0/4), got '{text}'") from exc
    if count < 1 or not 0 <= index < count:
        raise PrecomputeError(f"--shard {text}: N must be >= 1 and K in 0..{max(count - 1, 0)}")
    return index, count


def main(argv: Sequence[str] | None = None) -> PrecomputeResult:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], prog="python -m omnivla.data.precompute"
    )
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: next to the source)")
    parser.add_argument("--images", action="store_true", help="store PNG image features instead of videos")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--episodes", type=str, default=None, help="comma-separated source episodes")
    parser.add_argument(
        "--shard", type=str, default=None, help="K/N: compute episodes e with e %% N == K, publish nothing"
    )
    args, overrides = parser.parse_known_args(argv)
    shard = parse_shard(args.shard) if args.shard else None
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from omnivla.data.configured import configured

    run = configured(overrides)
    pipeline, source = run.pipeline, run.source
    episodes = [int(e) for e in args.episodes.split(",")] if args.episodes else None
    result = precompute(
        source.repo_id,
        source.root,
        pipeline,
        args.out,
        not args.images,
        args.batch_size,
        episodes,
        shard=shard,
    )
    print(f"precomputed {result.frames} frames in {result.seconds:.1f}s: {result.frames_per_s:.1f} frames/s")
    if shard is not None:
        print(f"shard {shard[0]}/{shard[1]} done; when all are, the same command without --shard publishes")
        return result
    print(
        f"dataset: {result.root} (repo_id {result.repo_id}); train with data=lerobot data.root={result.root} "
        f"data.repo_id={result.repo_id} and the same sensor/segmenter/prompter/representation overrides"
    )
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
