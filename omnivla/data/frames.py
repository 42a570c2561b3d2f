"""Fast sample access to a LeRobotDataset stored with image (not video) features.

lerobot 0.6.1 formats every row through Python lists, and its ``delta_timestamps`` query
(``hf_dataset[key][indices]``) formats the whole table each time: ~40 ms per sample plus O(dataset size)
for the action chunk, with raw radar and audio arrays in the rows. Reading the same Arrow table in NumPy
format is ~2 ms. :class:`ChunkedFrames` does that and builds the action chunk with exactly lerobot's rule
(indices clamped to the episode, ``action_is_pad`` outside it); a test checks it against
``LeRobotDataset(delta_timestamps=...)`` item by item. Datasets with video features use lerobot's own path.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset


class ChunkedFrames(Dataset):
    """Items like ``LeRobotDataset(..., delta_timestamps={"action": [0, 1/fps, ...]})[i]``."""

    def __init__(self, dataset, chunk_size: int) -> None:
        if dataset.meta.video_keys:
            raise ValueError("ChunkedFrames reads image datasets; use LeRobotDataset for video features")
        self.dataset = dataset
        self.meta = dataset.meta
        self.rows = dataset.hf_dataset.with_format("numpy")
        self.camera_keys = list(self.meta.camera_keys)
        self.deltas = np.arange(chunk_size)
        episode = np.asarray(dataset.hf_dataset.data.column("episode_index").to_numpy())
        actions = np.stack(dataset.hf_dataset.select_columns(["action"]).with_format("numpy")["action"])
        self._tasks = list(self.meta.tasks.index)  # task_index -> text, without a pandas lookup per item
        self._actions = torch.from_numpy(actions.astype(np.float32))
        self._bounds = {
            int(e): (
                int(self.meta.episodes[int(e)]["dataset_from_index"]),
                int(self.meta.episodes[int(e)]["dataset_to_index"]),
            )
            for e in np.unique(episode)
        }

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, idx: int) -> dict[str, Any]:
        row = self.rows[int(idx)]
        abs_idx, ep_idx = int(row["index"]), int(row["episode_index"])
        start, end = self._bounds[ep_idx]
        wanted = abs_idx + self.deltas
        query = np.clip(wanted, start, end - 1)
        item: dict[str, Any] = {}
        for key, value in row.items():
            if key in self.camera_keys:  # uint8 HWC -> float CHW in [0, 1], as lerobot returns
                item[key] = torch.from_numpy(np.array(value)).permute(2, 0, 1).float().div_(255.0)
            else:
                item[key] = torch.from_numpy(np.array(value))
        # an episode's rows are contiguous, so frame abs_idx + d is row idx + d
        item["action"] = self._actions[int(idx) + (query - abs_idx)]
        item["action_is_pad"] = torch.from_numpy((wanted < start) | (wanted >= end))
        item["task"] = self._tasks[int(row["task_index"])]
        return item
