"""The lerobot view: cameras (OmniVLA's sensor images among them), state and action only, so lerobot's own
policies train on OmniVLA's representation without taking raw sensor streams as state."""

from __future__ import annotations

import json
import os
import re
import sys

import numpy as np
import pytest
from lerobot.configs.types import FeatureType
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.feature_utils import dataset_to_policy_features

from omnivla.data import precompute as pc
from omnivla.data.lerobot_view import write_view
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.samples import precomputed_key
from tests.helpers import warm

RGB = "observation.images.top"


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """(source, precomputed) LeRobotDatasets of a small thermal dataset."""
    spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=2, episode_length=6)
    repo_id, root = ensure_synthetic_dataset(spec, tmp_path_factory.mktemp("src"))
    pipeline = SensorPipeline.from_config(
        {"thermal": {"plugin": "thermal"}},
        {"mode": "masked"},
        {"plugin": "oracle"},
        {"plugin": "static"},
        RGB,
    )
    out = tmp_path_factory.mktemp("pre") / "precomputed"
    result = pc.precompute(repo_id, root, pipeline, out, videos=False, progress=False)
    return LeRobotDataset(repo_id, root=root), LeRobotDataset(result.repo_id, root=result.root)


@pytest.mark.parametrize("mode", ["rgb", "raw", "masked"])
def test_the_view_holds_cameras_state_and_action_with_the_precomputed_pixels(datasets, mode, tmp_path):
    source, precomputed = datasets
    view = write_view(precomputed, ["thermal"], mode, tmp_path / "view", "me/view", videos=False)
    out = LeRobotDataset("me/view", root=view.root)
    policy_features = dataset_to_policy_features(out.meta.features)
    by_type = {t: sorted(k for k, f in policy_features.items() if f.type is t) for t in FeatureType}
    cameras = [RGB] if mode == "rgb" else ["observation.images.thermal", RGB]
    assert by_type[FeatureType.VISUAL] == cameras
    assert by_type[FeatureType.STATE] == ["observation.state"]  # no raw stream, no label map
    assert out.meta.total_episodes == source.meta.total_episodes and len(out) == len(source)
    rows = out.hf_dataset.with_format("numpy")
    pre_rows = precomputed.hf_dataset.with_format("numpy")
    for i in (0, 7):
        np.testing.assert_array_equal(np.array(rows[i][RGB]), np.array(pre_rows[i][RGB]))
        np.testing.assert_array_equal(rows[i]["action"], pre_rows[i]["action"])
        if mode != "rgb":
            expected = np.array(pre_rows[i][precomputed_key("thermal", mode)])
            np.testing.assert_array_equal(np.array(rows[i]["observation.images.thermal"]), expected)


def test_a_sensor_view_of_a_dataset_without_precomputed_images_names_the_key(datasets, tmp_path):
    source, _ = datasets
    with pytest.raises(KeyError, match=re.escape(precomputed_key("thermal", "masked"))):
        write_view(source, ["thermal"], "masked", tmp_path / "view", "me/view", videos=False)
    assert not (tmp_path / "view").exists()


def _lerobot_train(view_root, repo_id, out_dir) -> tuple[dict, list[float]]:
    """A few steps of lerobot's own ACT (ResNet18 from scratch: offline) through its CLI; (saved config,
    data seconds per step)."""
    command = [
        os.path.join(os.path.dirname(sys.executable), "lerobot-train"),
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={view_root}",
        "--policy.type=act",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--policy.pretrained_backbone_weights=null",
        "--steps=3",
        "--batch_size=2",
        "--log_freq=1",
        "--save_freq=3",
        "--num_workers=0",
        "--wandb.enable=false",
        f"--output_dir={out_dir}",
    ]
    done = warm.run(
        command, capture_output=True, text=True, timeout=600, env=os.environ | {"HF_HUB_OFFLINE": "1"}
    )
    log = done.stdout + done.stderr
    assert done.returncode == 0, log[-4000:]
    config = json.loads((out_dir / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    return config, [float(s) for s in re.findall(r"data_s:([0-9.]+)", log)]


@pytest.mark.parametrize("mode", ["rgb", "masked"])
def test_lerobot_train_fits_act_on_the_view(datasets, mode, tmp_path):
    _, precomputed = datasets
    view = write_view(precomputed, ["thermal"], mode, tmp_path / "view", "me/view", videos=False)
    config, data_s = _lerobot_train(view.root, "me/view", tmp_path / "act")
    inputs = sorted(config["input_features"])
    cameras = [RGB] if mode == "rgb" else ["observation.images.thermal", RGB]
    assert inputs == sorted([*cameras, "observation.state"])
    assert len(data_s) == 3
    print(f"lerobot-train ACT on the {mode} view: data {np.mean(data_s):.3f} s per step")
