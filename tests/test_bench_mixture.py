"""bench/mixture.py: its scenes are what it says, its measure tells choosing from averaging, and it runs."""

from __future__ import annotations

import importlib.util
import json
import os
import sys

import pytest
import torch

from tests.conftest import ROOT
from tests.helpers import warm

spec = importlib.util.spec_from_file_location("bench_mixture", ROOT / "bench" / "mixture.py")
mixture = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mixture)


@pytest.mark.parametrize("target", mixture.TARGETS)
def test_scenes_draw_two_blobs_apart_and_the_goal_the_target_names(target):
    images, pos, goal = mixture.scenes(64, target, torch.Generator().manual_seed(0))
    assert images.shape == (64, 3, 64, 64) and ((pos[:, 0] - pos[:, 1]).norm(dim=-1) >= 0.5).all()
    to_blob = (goal[:, None] - pos).norm(dim=-1)
    if target == "mean":
        torch.testing.assert_close(goal, (pos[:, 0] + pos[:, 1]) / 2)
    elif target == "marked":
        assert (to_blob[:, 0] == 0).all()
    else:  # either blob, each about half the time
        assert (to_blob.min(dim=-1).values == 0).all() and 16 < int((to_blob[:, 0] == 0).sum()) < 48
    # the pixel at a blob's centre has its colour: blob 0 blue only when marked
    centre = ((pos + 1) / 2 * 63).round().long()
    for k in range(2):
        pixel = images[torch.arange(64), :, centre[:, k, 1], centre[:, k, 0]]
        blue = target == "marked" and k == 0
        assert ((pixel[:, 2] > 0.8) == blue).all() and ((pixel[:, 0] > 0.8) != blue).all()


def test_a_pool_of_training_scenes_keeps_each_scenes_goal_as_a_dataset_does():
    generator = torch.Generator().manual_seed(0)
    goal_of: dict[bytes, tuple[float, ...]] = {}
    for images, goal in mixture.training_batches("choice", 16, 3, generator, steps=20):
        for image, g in zip(images, goal, strict=True):
            goal_of.setdefault(image.numpy().tobytes(), tuple(g.tolist()))
            assert goal_of[image.numpy().tobytes()] == tuple(g.tolist())  # drawn once per scene
    assert len(goal_of) == 3
    fresh = [img for images, _ in mixture.training_batches("choice", 16, 0, generator, 2) for img in images]
    assert len({image.numpy().tobytes() for image in fresh}) == 32  # fresh scenes every batch


def test_landing_tells_choosing_from_averaging():
    pos = torch.tensor([[[-0.5, 0.0], [0.5, 0.0]]])  # one scene, blobs 1 apart
    choosing = torch.tensor([[[-0.5, 0.0]], [[-0.5, 0.0]], [[0.5, 0.0]]])  # samples on blob 0, 0, then 1
    got = mixture.landing(choosing, pos)
    assert got["landed"] == 1 and got["to_nearest"] == 0 and got["to_midpoint"] == pytest.approx(0.5)
    assert got["samples_disagree"] == pytest.approx(1 / 3) and got["blob0"] == pytest.approx(2 / 3)
    averaging = torch.zeros(3, 1, 2)  # all at the midpoint
    got = mixture.landing(averaging, pos)
    assert got["landed"] == 0 and got["to_nearest"] == pytest.approx(0.5) and got["to_midpoint"] == 0


def test_the_bench_trains_samples_and_prints_one_json_line(tmp_path):
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONPATH": str(ROOT)}
    args = [
        "--steps=2",
        "--scenes=3",
        "--samples=2",
        "--train-scenes=3",
        f"--assets={tmp_path}",
        "--set",
        "time_sampling_beta_beta=3",
    ]
    done = warm.run(
        [sys.executable, str(ROOT / "bench" / "mixture.py"), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert (
        result["target"] == "choice"
        and result["steps"] == 2
        and result["train_scenes"] == 3
        and result["set"] == {"time_sampling_beta_beta": 3}
    )
    assert 0 <= result["landed"] <= 1 and result["to_nearest"] >= 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--train-scenes", "-1"], "--train-scenes must be >= 0, got -1"),
        (["--set", "no_value"], "--set takes FIELD=VALUE, got 'no_value'"),
    ],
)
def test_a_bad_argument_is_named(args, message):
    done = warm.run(
        [sys.executable, str(ROOT / "bench" / "mixture.py"), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and message in done.stderr
