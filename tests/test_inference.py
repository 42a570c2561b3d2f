"""The inference API acts on raw observations exactly as training saw them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from omnivla.backbones.base import SensorMismatchError
from omnivla.data.synthetic import SyntheticSpec, episode_seed
from omnivla.inference import OmniVLAPolicy
from omnivla.registry import SENSORS
from omnivla.sim.tabletop import TabletopSim
from omnivla.training.callbacks import export_policy
from omnivla.training.train import build
from tests.conftest import TINY_DATA, compose_config

SENSOR_CHOICE = ["+sensor.mmwave.plugin=mmwave"]  # thermal (default) + mmwave with its defaults


@pytest.fixture(scope="module")
def trained(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    overrides = [f"data.dir={data_dir}", *TINY_DATA, "train.batch_size=2", "logger=csv", *SENSOR_CHOICE]
    module, datamodule = build(compose_config(overrides, out))
    datamodule.setup("fit")
    export_policy(module, out / "policy")
    return module, datamodule, out / "policy"


def sim_observation(task: str = "thermal", t: int = 0) -> dict:
    spec = SyntheticSpec(episodes_per_task=2, episode_length=12)
    sensors = {name: SENSORS.build(name) for name in spec.sensors}
    sim = TabletopSim(sensors, image_size=spec.image_size, episode_length=spec.episode_length, fps=spec.fps)
    episode = sim.run_episode(task, seed=episode_seed(spec, 0, task))
    frame = episode.frames[t]
    obs = {k: v for k, v in frame.items() if k != "action"}
    for sensor in sensors.values():  # the robot gives native frames (complex radar IQ), not storage arrays
        obs[sensor.raw_key] = sensor.from_storage(frame[sensor.raw_key])
    obs["task"] = episode.task
    return obs


def test_raw_observation_gives_the_training_pixels_and_actions(trained):
    module, datamodule, folder = trained
    policy = OmniVLAPolicy.from_pretrained(folder)
    assert sorted(policy.pipeline.sensors) == ["mmwave", "thermal"]
    # frame 0 of episode 0 (the first thermal episode), from whichever split holds it
    (split,) = [d for d in (datamodule.train_set, datamodule.val_set) if d.dataset[0]["episode_index"] == 0]
    sample = split[0]
    obs = sim_observation("thermal", 0)
    batch = policy._batch(obs)
    for key in ("observation.images.thermal", "observation.images.mmwave", "observation.images.top"):
        torch.testing.assert_close(batch[key][0], sample[key], rtol=0, atol=0, msg=key)

    module.policy.eval()
    training_batch = {k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in sample.items()}
    training_batch.pop("action")
    torch.manual_seed(3)
    expected = module.postprocessor(module.policy.predict_action_chunk(module.preprocessor(training_batch)))
    torch.manual_seed(3)
    np.testing.assert_allclose(policy.predict_action_chunk(obs), expected[0].numpy(), rtol=1e-5, atol=1e-5)


def test_select_action_steps_through_the_chunk_and_reset_clears_it(trained):
    policy = OmniVLAPolicy.from_pretrained(trained[2])
    obs = sim_observation()
    torch.manual_seed(0)
    chunk = policy.predict_action_chunk(obs)
    policy.reset()
    torch.manual_seed(0)
    first = policy.select_action(obs)
    second = policy.select_action(obs)
    assert first.shape == (4,)
    np.testing.assert_allclose(first, chunk[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(second, chunk[1], rtol=1e-5, atol=1e-5)


def test_missing_and_unexpected_sensors(trained):
    obs = sim_observation()
    without_radar = {k: v for k, v in obs.items() if k != "observation.sensors.mmwave"}
    with pytest.raises(
        SensorMismatchError, match=r"\['mmwave', 'thermal'\].*\['acoustic', 'thermal'\].*blank"
    ):
        OmniVLAPolicy.from_pretrained(trained[2]).predict_action_chunk(without_radar)
    blank = OmniVLAPolicy.from_pretrained(trained[2], missing_sensor="blank")
    assert np.isfinite(blank.predict_action_chunk(without_radar)).all()
    assert blank.last_flags == {"blank_sensors": ["mmwave"]}
    batch = blank._batch(without_radar)
    torch.testing.assert_close(batch["observation.images.mmwave"], batch["observation.images.top"])
    # a stream the checkpoint does not use (the sim also records acoustic) changes nothing
    no_acoustic = {k: v for k, v in obs.items() if k != "observation.sensors.acoustic"}
    with_stream, without = blank._batch(obs), blank._batch(no_acoustic)
    assert with_stream.keys() == without.keys() and with_stream["task"] == without["task"]
    for key in (k for k in with_stream if k != "task"):
        torch.testing.assert_close(with_stream[key], without[key])


def test_blank_sensor_fallbacks_accumulate_across_steps(trained, caplog):
    """With a sensor missing, the present sensors' fallbacks are counted in the policy's own empty-mask
    policy: the count grows step by step and the fallback is logged once, not every step."""
    blank = OmniVLAPolicy.from_pretrained(trained[2], missing_sensor="blank")
    obs = {k: v for k, v in sim_observation().items() if k != "observation.sensors.mmwave"}
    obs["observation.object_labels"] = np.zeros_like(obs["observation.object_labels"])  # nothing found
    with caplog.at_level("WARNING", logger="omnivla.perception.fallback"):
        for step in range(1, 4):
            blank._batch(obs)
            assert blank.pipeline.fallback.counts["thermal"] == step
    assert len([r for r in caplog.records if "empty-mask fallback" in r.getMessage()]) == 1


def test_bad_rgb_is_named_and_other_frame_sizes_work(trained):
    policy = OmniVLAPolicy.from_pretrained(trained[2])
    obs = sim_observation()
    with pytest.raises(ValueError, match="observation.images.top"):
        policy.predict_action_chunk({**obs, "observation.images.top": obs["observation.images.top"][..., 0]})
    with pytest.raises(KeyError, match="observation.state"):
        policy.predict_action_chunk({k: v for k, v in obs.items() if k != "observation.state"})
    big = dict(obs)  # a 96 x 128 camera: sensor images follow the frame, the backbone pads and resizes
    big["observation.images.top"] = cv2.resize(
        obs["observation.images.top"], (128, 96), interpolation=cv2.INTER_NEAREST
    )
    big["observation.object_labels"] = cv2.resize(
        obs["observation.object_labels"], (128, 96), interpolation=cv2.INTER_NEAREST
    )
    assert policy._batch(big)["observation.images.thermal"].shape == (1, 3, 96, 128)
    assert np.isfinite(policy.predict_action_chunk(big)).all()


@pytest.mark.parametrize("missing", [None, "mmwave"])
def test_lerobots_own_api_acts_on_raw_observations_as_omnivla_policy_does(trained, missing):
    """The exported preprocessor starts with the sensor step, so lerobot's loader, its
    prepare_observation_for_inference and the policy class alone give OmniVLAPolicy's action bit for bit."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors
    from lerobot.policies.utils import prepare_observation_for_inference

    from omnivla.backbones.sensor_step import STEP_NAME

    folder = trained[2]
    obs = {k: v for k, v in sim_observation("thermal", 3).items() if k != f"observation.sensors.{missing}"}
    task = obs.pop("task")
    how = "blank" if missing else "error"
    ours = OmniVLAPolicy.from_pretrained(folder, missing_sensor=how)
    torch.manual_seed(5)
    want = ours.predict_action_chunk({**obs, "task": task})

    config = PreTrainedConfig.from_pretrained(folder)
    policy = get_policy_class(config.type).from_pretrained(folder)
    overrides = {STEP_NAME: {"missing_sensor": how}}
    pre, post = make_pre_post_processors(policy.config, str(folder), preprocessor_overrides=overrides)
    assert type(pre.steps[0])._registry_name == STEP_NAME
    batch = prepare_observation_for_inference(
        {k: np.array(v) for k, v in obs.items()}, torch.device("cpu"), task
    )
    torch.manual_seed(5)
    with torch.no_grad():
        got = post(policy.predict_action_chunk(pre(batch)))[0].numpy()
    np.testing.assert_array_equal(got, want)
    assert pre.steps[0].last_flags == ({"blank_sensors": [missing]} if missing else {})
