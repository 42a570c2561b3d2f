"""Fast sample access to a LeRobotDataset stored with image (not video) features.

lerobot 0.6.1 formats every row through Python lists, and its ``delta_timestamps`` query
(``hf_dataset[key][indices]``) formats the whole table each time: ~40 ms per sample plus O(dataset size)
for the action chunk, with raw radar and audio arrays in the rows. Reading the same Arrow table in NumPy
format is ~2 ms. :class:`ChunkedFrames` does that and builds the action chunk with exactly lerobot's rule
(indices clamped to the episode, ``action_is_pad`` outside it); a test checks it against
``LeRobotDataset(delta_timestamps=...)`` item by item. Datasets with video features use lerobot's own path.

:class:`FrameReader` gives a dataset's frames as NumPy (cameras uint8 HWC) by episode or by index, for
precompute, conversion and previews.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import torch
from torch.utils.data import Dataset

from omnivla.perception.samples import to_float_chw, to_uint8_hwc

#: columns lerobot writes itself (never copied from a source frame when writing a new dataset)
AUTO_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
#: columns :class:`ChunkedFrames` reads to build an item, kept whatever columns are asked for
_ITEM_COLUMNS = ("index", "episode_index", "task_index")


def episode_range(meta, episode: int) -> tuple[int, int]:
    """(first, end) absolute frame indices of ``episode`` (end exclusive)."""
    info = meta.episodes[int(episode)]
    return int(info["dataset_from_index"]), int(info["dataset_to_index"])


class ChunkedFrames(Dataset):
    """Items like ``LeRobotDataset(..., delta_timestamps={"action": [0, 1/fps, ...]})[i]``.

    ``columns``: the columns to read (default all), e.g. without those the sample transform never reads
    (:meth:`SampleTransform.unused_keys`); ``index``, ``episode_index`` and ``task_index`` are always read.

    ``memory_mb``: when the columns read fit in this many MiB, they are decoded once into NumPy arrays and
    items are sliced from memory (~0.05 ms instead of ~3 ms per item through Arrow formatting, which on
    a small CPU run is most of a training step); 0 always reads from Arrow. Items are the same either way.
    """

    def __init__(
        self, dataset, chunk_size: int, columns: Sequence[str] | None = None, memory_mb: float = 0
    ) -> None:
        if dataset.meta.video_keys:
            raise ValueError("ChunkedFrames reads image datasets; use LeRobotDataset for video features")
        self.meta = dataset.meta
        table = dataset.hf_dataset
        if columns is not None:
            keep = set(columns) | set(_ITEM_COLUMNS)
            table = table.select_columns([c for c in table.column_names if c in keep])
        self.rows = table.with_format("numpy")
        self.camera_keys = set(self.meta.camera_keys)
        self.deltas = np.arange(chunk_size)
        episode = np.asarray(dataset.hf_dataset.data.column("episode_index").to_numpy())
        actions = np.stack(dataset.hf_dataset.select_columns(["action"]).with_format("numpy")["action"])
        self._tasks = list(self.meta.tasks.index)  # task_index -> text, without a pandas lookup per item
        self._actions = torch.from_numpy(actions.astype(np.float32))
        self._bounds = {int(e): episode_range(self.meta, e) for e in np.unique(episode)}
        self._columns = self._load_columns(memory_mb) if memory_mb > 0 and len(self.rows) else None

    def _load_columns(self, memory_mb: float) -> dict[str, np.ndarray] | None:
        """Every column read, as one array per column, if the estimate from the first row fits."""
        first = self.rows[0]
        row_bytes = sum(np.asarray(v).nbytes for v in first.values())
        if row_bytes * len(self.rows) > memory_mb * 2**20:
            return None
        last = self.rows[len(self.rows) - 1]
        return {key: _column_array(self.rows, key, first[key], last[key]) for key in first}

    def _row(self, idx: int) -> dict[str, Any]:
        if self._columns is None:
            return self.rows[idx]
        return {key: column[idx] for key, column in self._columns.items()}

    def frame_positions(self) -> np.ndarray:
        """Each item's frame number within its episode (0: the episode's first frame)."""
        index = np.asarray(self.rows["index"], dtype=np.int64)
        starts = np.array([self._bounds[int(e)][0] for e in self.rows["episode_index"]], dtype=np.int64)
        return index - starts

    @property
    def in_memory(self) -> bool:
        return self._columns is not None

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, idx: int) -> dict[str, Any]:
        row = self._row(int(idx))
        abs_idx, ep_idx = int(row["index"]), int(row["episode_index"])
        start, end = self._bounds[ep_idx]
        wanted = abs_idx + self.deltas
        query = np.clip(wanted, start, end - 1)
        item: dict[str, Any] = {}
        for key, value in row.items():
            if key in self.camera_keys:  # uint8 HWC -> float CHW in [0, 1], as lerobot returns
                item[key] = to_float_chw(value)
            else:
                item[key] = torch.from_numpy(np.array(value))
        # an episode's rows are contiguous, so frame abs_idx + d is row idx + d
        item["action"] = self._actions[int(idx) + (query - abs_idx)]
        item["action_is_pad"] = torch.from_numpy((wanted < start) | (wanted >= end))
        item["task"] = self._tasks[int(row["task_index"])]
        return item


def _column_array(rows, key: str, first_value, last_value) -> np.ndarray:
    """Column ``key`` of ``rows`` (a NumPy-formatted ``datasets.Dataset``) as one array, as row formatting
    would give it: read straight from Arrow (images decoded by OpenCV), ~20x faster than formatting 3000
    rows one by one; a column it cannot read that way, or whose first or last row differs, is formatted
    row by row."""
    fast = _arrow_column_array(rows, key)
    first = np.asarray(first_value)
    if (
        fast is not None
        and fast.shape[1:] == first.shape
        and np.array_equal(fast[0], first)
        and np.array_equal(fast[-1], np.asarray(last_value))
    ):
        return fast.astype(first.dtype, copy=False)
    return np.stack(list(rows[key]))


def _arrow_column_array(rows, key: str) -> np.ndarray | None:
    if getattr(rows, "_indices", None) is not None:  # a selection of rows: Arrow's order is not the rows'
        return None
    column = rows.data.column(key).combine_chunks()
    if column.null_count:
        return None
    if pa.types.is_struct(column.type) and column.type.get_field_index("bytes") >= 0:
        return _decode_images(column.field("bytes").to_pylist())
    values = column.storage if isinstance(column.type, pa.ExtensionType) else column
    shape = []
    while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
        lengths = values.value_lengths().unique() if pa.types.is_list(values.type) else None
        if lengths is not None and len(lengths) != 1:
            return None  # ragged
        size = lengths[0].as_py() if lengths is not None else values.type.list_size
        shape.append(size)
        values = values.flatten()
    if not (
        pa.types.is_integer(values.type)
        or pa.types.is_floating(values.type)
        or pa.types.is_boolean(values.type)
    ):
        return None
    return values.to_numpy(zero_copy_only=False).reshape(len(column), *shape)


def _decode_images(encoded: list[bytes | None]) -> np.ndarray | None:
    images = []
    for data in encoded:
        image = None if data is None else cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if image is None:
            return None
        images.append(
            cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if image.ndim == 3 and image.shape[2] == 3 else image
        )
    return np.stack(images)


class FrameReader:
    """A LeRobotDataset's frames as NumPy (cameras uint8 HWC) with their ``task`` text, by episode or by
    absolute index: read fast from Arrow for image datasets, through lerobot's decoder for video datasets.
    Built once per dataset (row positions, task list)."""

    def __init__(self, dataset) -> None:
        self.dataset = dataset
        self.meta = dataset.meta
        self._rows = None if self.meta.video_keys else dataset.hf_dataset.with_format("numpy")
        index = np.asarray(dataset.hf_dataset.data.column("index").to_numpy())
        self._position = {int(a): r for r, a in enumerate(index)}
        self._tasks = list(self.meta.tasks.index)  # task_index -> text
        self._starts: np.ndarray | None = None  # episodes' first indices, sorted (for locate)
        self._episodes: np.ndarray | None = None

    def episode_range(self, episode: int) -> tuple[int, int]:
        return episode_range(self.meta, episode)

    def episode(self, episode: int) -> Iterator[dict[str, Any]]:
        """The episode's frames in order."""
        start, end = self.episode_range(episode)
        for index in range(start, end):
            yield self.frame(index)

    def frame(self, index: int) -> dict[str, Any]:
        """The frame of absolute index ``index``."""
        r = self._position[int(index)]
        if self._rows is not None:
            item = {k: np.array(v) for k, v in self._rows[r].items()}
            item["task"] = self._tasks[int(item["task_index"])]
            return item
        cameras = set(self.meta.camera_keys)  # decoded as float CHW in [0, 1]
        return {
            k: to_uint8_hwc(v) if k in cameras else (v.numpy() if isinstance(v, torch.Tensor) else v)
            for k, v in self.dataset[r].items()
        }

    def locate(self, index: int) -> tuple[int, int]:
        """(episode, frame offset in it) of absolute index ``index``."""
        if self._starts is None:
            ranges = [self.episode_range(e) for e in range(self.meta.total_episodes)]
            order = sorted(range(len(ranges)), key=lambda e: ranges[e][0])
            self._episodes = np.asarray(order, dtype=np.int64)
            self._starts = np.asarray([ranges[e][0] for e in order], dtype=np.int64)
        i = int(np.searchsorted(self._starts, index, side="right")) - 1
        if i >= 0:
            episode = int(self._episodes[i])
            start, end = self.episode_range(episode)
            if start <= index < end:
                return episode, int(index) - start
        raise IndexError(f"frame index {index} is in no episode of the dataset")
