"""LightningDataModule over a LeRobotDataset, with the sensor pipeline applied per sample.

Episodes are split into train/val by episode index (never by frame, so val frames never leak from training
episodes). The action chunk comes from lerobot's ``delta_timestamps``.
"""

from __future__ import annotations

import logging
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler, WeightedRandomSampler

from omnivla.data.sources import DatasetSource
from omnivla.data.streams import check_streams
from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.samples import SampleTransform

log = logging.getLogger(__name__)


class PipelineDataset(Dataset):
    """Wraps a LeRobotDataset (or :class:`ChunkedFrames`); each item passes through the sample transform.

    ``cache_mb`` > 0 keeps each item's sensor images once rendered, up to that many MiB: a training run reads
    every frame once per epoch, and the rendering (calibration, segmentation, blending) gives the same images
    every time, so it is done once per frame instead of once per epoch.
    """

    def __init__(self, dataset, transform: SampleTransform, cache_mb: float = 0) -> None:
        self.dataset = dataset
        self.transform = transform
        self.cache_bytes = int(cache_mb * 2**20)
        self._cache: dict[int, dict[str, torch.Tensor]] = {}
        self._cached_bytes = 0

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int) -> dict[str, Any]:
        sample = self.dataset[index]
        images = self._cache.get(index)
        if images is None:
            images = self.transform.images(sample)
            size = sum(t.numel() * t.element_size() for t in images.values())
            if self._cached_bytes + size <= self.cache_bytes:
                self._cache[index] = images
                self._cached_bytes += size
        return self.transform(sample, images)


def check_start_frames(weight: float, frames: int) -> None:
    """``train.start_frame_weight`` and ``train.start_frames``, checked before any data is made."""
    if isinstance(weight, bool) or not isinstance(weight, int | float) or not weight > 0:
        raise ValueError(f"train.start_frame_weight must be a number > 0, got {weight!r}")
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ValueError(f"train.start_frames must be an integer >= 1, got {frames!r}")


def frame_positions(dataset) -> np.ndarray:
    """Each item's frame number within its episode, for a :class:`ChunkedFrames` or a LeRobotDataset."""
    from omnivla.data.frames import ChunkedFrames

    if isinstance(dataset, ChunkedFrames):
        return dataset.frame_positions()
    return np.asarray(dataset.hf_dataset.with_format("numpy")["frame_index"], dtype=np.int64)


class OmniVLADataModule(L.LightningDataModule):
    def __init__(
        self,
        source: DatasetSource,
        pipeline: SensorPipeline,
        chunk_size: int,
        batch_size: int = 8,
        num_workers: int = 0,
        val_fraction: float = 0.2,
        seed: int = 0,
        memory_mb: float = 0,
        start_frame_weight: float = 1.0,
        start_frames: int = 1,
    ) -> None:
        super().__init__()
        check_start_frames(start_frame_weight, start_frames)
        self.start_frame_weight = float(start_frame_weight)
        self.start_frames = start_frames
        self.memory_mb = memory_mb
        self.source = source
        self.pipeline = pipeline
        self.chunk_size = chunk_size
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.val_fraction = val_fraction
        self.seed = seed
        self._meta = None
        #: dataset sample -> policy sample, assembled once the dataset is known (:attr:`meta`)
        self.transform: SampleTransform | None = None
        self.train_set: PipelineDataset | None = None
        self.val_set: PipelineDataset | None = None

    @property
    def meta(self):
        """LeRobotDatasetMetadata (features, stats, fps), loaded once."""
        if self._meta is None:
            from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

            from omnivla.data.precomputed import PolicyMetadata, precomputed_matches

            meta = LeRobotDatasetMetadata(
                self.source.repo_id, root=self.source.root, revision=self.source.revision
            )
            check_streams(meta.features, self.pipeline, self.source.repo_id)
            # images precomputed for exactly these settings are read, not recomputed (stale ones are ignored)
            precomputed = precomputed_matches(meta.root, self.pipeline)
            self.transform = SampleTransform.assemble(self.pipeline, precomputed=precomputed)
            if self.pipeline.mode == "masked" and not precomputed:
                self.pipeline.segmenter.preflight()  # an unreachable segmentation model fails now
            self._meta = PolicyMetadata(meta)
        return self._meta

    def split_episodes(self) -> tuple[list[int], list[int]]:
        n = self.meta.total_episodes
        order = np.random.default_rng(self.seed).permutation(n).tolist()
        n_val = int(round(n * self.val_fraction)) if n > 1 else 0
        n_val = min(max(n_val, 1 if n > 1 and self.val_fraction > 0 else 0), n - 1)
        return sorted(order[n_val:]), sorted(order[:n_val])

    def _dataset(self, episodes: list[int]) -> PipelineDataset:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from omnivla.data.frames import ChunkedFrames

        fps = self.meta.fps
        source = {"repo_id": self.source.repo_id, "root": self.source.root, "revision": self.source.revision}
        if self.meta.video_keys:  # lerobot's own path: decodes video frames, chunks actions by timestamp
            delta = {"action": [i / fps for i in range(self.chunk_size)]}
            return PipelineDataset(
                LeRobotDataset(**source, episodes=episodes, delta_timestamps=delta), self.transform
            )
        dataset = LeRobotDataset(**source, episodes=episodes)
        # columns the sample transform never reads (raw streams when precomputed images are read, label
        # maps when no segmenter runs, other precomputed images) are left out once, not decoded per item
        unused = self.transform.unused_keys(dataset.meta.features)
        kept = [c for c in dataset.hf_dataset.column_names if c not in unused]
        return PipelineDataset(
            ChunkedFrames(dataset, self.chunk_size, columns=kept, memory_mb=self.memory_mb),
            self.transform,
            cache_mb=self.memory_mb,
        )

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is not None:
            return
        train_eps, val_eps = self.split_episodes()
        self.train_set = self._dataset(train_eps)
        self.val_set = self._dataset(val_eps) if val_eps else None
        log.info("dataset %s: %d train / %d val episodes", self.source.repo_id, len(train_eps), len(val_eps))

    def _loader(self, dataset, shuffle: bool, sampler: Sampler | None = None) -> DataLoader:
        return DataLoader(
            dataset,
            batch_size=self.batch_size,
            shuffle=shuffle and sampler is None,
            sampler=sampler,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
            drop_last=shuffle and len(dataset) > self.batch_size,
            generator=torch.Generator().manual_seed(self.seed),
        )

    def start_frame_sampler(self, dataset: PipelineDataset) -> WeightedRandomSampler | None:
        """``start_frame_weight`` w != 1: each episode's first ``start_frames`` frames are drawn w times as
        often as any other (with replacement, an epoch's worth of items per epoch). From its home pose the
        policy's first chunk decides where the arm goes, and whole chunks run before it looks again; yet that
        frame is one of an episode's (30 on the tabletop), so an epoch shows each start once. None: every
        frame alike, shuffled."""
        if self.start_frame_weight == 1.0:
            return None
        start = frame_positions(dataset.dataset) < self.start_frames
        weights = torch.from_numpy(np.where(start, self.start_frame_weight, 1.0))
        log.info(
            "start frames: %d of %d drawn %g times as often",
            int(start.sum()),
            len(start),
            self.start_frame_weight,
        )
        generator = torch.Generator().manual_seed(self.seed)
        return WeightedRandomSampler(weights, len(weights), replacement=True, generator=generator)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, shuffle=True, sampler=self.start_frame_sampler(self.train_set))

    def val_dataloader(self):
        return [] if self.val_set is None else self._loader(self.val_set, shuffle=False)
