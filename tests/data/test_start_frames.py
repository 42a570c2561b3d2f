"""train.start_frame_weight: each episode's first frames are drawn as often as the weight says."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch.utils.data import RandomSampler

from omnivla.data.datamodule import DatasetSource, OmniVLADataModule, frame_positions
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from tests.conftest import compose_config
from tests.data.test_precompute import pipeline

EPISODES, LENGTH = 4, 12


@pytest.fixture(scope="module")
def source(data_dir):
    repo_id, root = ensure_synthetic_dataset(
        SyntheticSpec(
            tasks=("thermal",), sensors=("thermal",), episodes_per_task=EPISODES, episode_length=LENGTH
        ),
        data_dir,
    )
    return DatasetSource(repo_id, root)


def datamodule(source, **kwargs) -> OmniVLADataModule:
    dm = OmniVLADataModule(source, pipeline(), chunk_size=2, batch_size=4, val_fraction=0.0, **kwargs)
    dm.setup()
    return dm


def test_frame_positions_count_from_each_episodes_first_frame_as_lerobot_numbers_them(source):
    dm = datamodule(source)
    reference = LeRobotDataset(source.repo_id, root=source.root)
    expected = [int(reference[i]["frame_index"]) for i in range(len(reference))]
    assert frame_positions(dm.train_set.dataset).tolist() == expected == list(range(LENGTH)) * EPISODES
    assert frame_positions(reference).tolist() == expected  # lerobot's own dataset (the video path)


@pytest.mark.parametrize(("weight", "frames"), [(30.0, 1), (5.0, 2), (0.25, 1)])
def test_start_frames_are_drawn_weight_times_as_often_as_any_other(source, weight, frames):
    dm = datamodule(source, start_frame_weight=weight, start_frames=frames)
    loader = dm.train_dataloader()
    positions = frame_positions(dm.train_set.dataset)
    drawn = np.concatenate([positions[list(loader.sampler)] for _ in range(200)])
    # probability proportional to the weights: E*frames start frames of weight w, the others of weight 1
    starts, others = EPISODES * frames, EPISODES * (LENGTH - frames)
    expected = weight * starts / (weight * starts + others)
    assert (drawn < frames).mean() == pytest.approx(expected, abs=0.02)
    # among the other frames every position is drawn alike
    rest = np.bincount(drawn[drawn >= frames], minlength=LENGTH)[frames:]
    assert rest.min() > 0.85 * rest.mean()
    assert len(loader.sampler) == len(dm.train_set)  # an epoch is as many items as before


def test_weight_one_keeps_lerobots_shuffle_of_every_frame_once(source):
    loader = datamodule(source).train_dataloader()
    assert isinstance(loader.sampler, RandomSampler)
    assert sorted(loader.sampler) == list(range(EPISODES * LENGTH))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("train.start_frame_weight=0", "train.start_frame_weight must be a number > 0, got 0"),
        ("train.start_frame_weight=-2", "train.start_frame_weight must be a number > 0, got -2"),
        ("train.start_frame_weight=many", "train.start_frame_weight must be a number > 0, got 'many'"),
        ("train.start_frames=0", "train.start_frames must be an integer >= 1, got 0"),
        ("train.start_frames=1.5", "train.start_frames must be an integer >= 1, got 1.5"),
    ],
)
def test_a_bad_start_frame_setting_is_named(tmp_path, override, message):
    from omnivla.training.train import build

    cfg = compose_config([override, f"data.dir={tmp_path}"], tmp_path)
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        build(cfg)


def test_the_sampler_draws_the_same_items_for_the_same_seed(source):
    first = list(datamodule(source, start_frame_weight=3.0).train_dataloader().sampler)
    again = list(datamodule(source, start_frame_weight=3.0).train_dataloader().sampler)
    other = list(datamodule(source, start_frame_weight=3.0, seed=1).train_dataloader().sampler)
    assert first == again != other
    assert torch.tensor(first).unique().numel() > 1
