"""End to end: every sensor x representation x backbone trains; checkpoints export, reload and resume."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from omnivla.data.streams import MissingStreamError
from omnivla.registry import SENSORS, UnknownPluginError
from omnivla.training.train import build, train
from tests.conftest import TINY_DATA, compose_config

SENSOR_OPTIONS = {
    "thermal": ["thermal"],
    "mmwave": ["mmwave"],
    "acoustic": ["acoustic"],
    "all": ["thermal", "mmwave", "acoustic"],
}


@pytest.mark.parametrize(
    ("sensor", "representation", "backbone"),
    list(itertools.product(SENSOR_OPTIONS, ["rgb", "raw", "masked"], ["smolvla", "pi0"])),
)
def test_every_combination_takes_a_training_step(sensor, representation, backbone, tiny_overrides, tmp_path):
    cfg = compose_config(
        [*tiny_overrides, f"sensor={sensor}", f"representation={representation}", f"backbone={backbone}"],
        tmp_path,
    )
    module, datamodule = build(cfg)
    datamodule.setup("fit")
    batch = next(iter(datamodule.train_dataloader()))
    sensor_keys = (
        [] if representation == "rgb" else [f"observation.images.{s}" for s in SENSOR_OPTIONS[sensor]]
    )
    assert list(module.policy.config.image_features) == [*sensor_keys, "observation.images.top"]
    assert set(module.policy.model.sensor_projectors) == {k.rsplit(".", 1)[-1] for k in sensor_keys}
    for key in sensor_keys:
        assert torch.isfinite(batch[key]).all() and batch[key].shape[1:] == (3, 64, 64)
    assert not any(k.startswith("observation.sensors.") for k in batch)
    loss = module.training_step(batch, 0)
    loss.backward()
    assert torch.isfinite(loss)


@pytest.mark.parametrize("sensor", ["thermal", "mmwave", "acoustic"])
def test_training_samples_are_eq3_inside_the_object_masks_and_rgb_outside(sensor, tiny_overrides, tmp_path):
    """Eq. 3 with alpha = 1, checked against the data's own object masks and the sensor's own image chain."""
    cfg = compose_config([*tiny_overrides, f"sensor={sensor}", "representation=masked"], tmp_path)
    _, datamodule = build(cfg)
    datamodule.setup("fit")
    plugin = datamodule.pipeline.sensors[sensor]
    checked = 0
    for index in range(0, len(datamodule.train_set), 5):
        raw = datamodule.train_set.dataset[index]
        item = datamodule.train_set[index]
        inside = raw["observation.object_labels"].numpy() > 0
        if not inside.any():
            continue
        stream = raw[f"observation.sensors.{sensor}"].numpy()
        sensor_image = plugin.image(plugin.from_storage(stream), inside.shape)  # uint8 (H, W, 3)
        masked = (item[f"observation.images.{sensor}"].permute(1, 2, 0).numpy() * 255).round()
        rgb = (raw["observation.images.top"].permute(1, 2, 0).numpy() * 255).round()
        np.testing.assert_array_equal(masked[inside], sensor_image[inside])
        np.testing.assert_array_equal(masked[~inside], rgb[~inside])
        checked += 1
    assert checked >= 3


def test_gradient_norm_and_loss_terms_are_logged_on_every_logging_step(tiny_overrides, tmp_path):
    """They are computed only on the steps the trainer writes (every log_every_n_steps); each written row
    must still carry them."""
    import csv

    overrides = [
        *tiny_overrides,
        "train.max_steps=6",
        "train.log_every_n_steps=2",
        "train.val_check_interval=6",
    ]
    train(compose_config(overrides, tmp_path), tmp_path)
    with open(tmp_path / "csv" / "metrics.csv") as f:
        rows = [row for row in csv.DictReader(f) if row.get("train/loss")]
    assert len(rows) == 3
    for row in rows:
        assert row["train/grad_norm"] and float(row["train/grad_norm"]) > 0, row
        assert row["train/losses_after_forward"], row


def test_train_exports_a_policy_and_resumes_from_the_lightning_checkpoint(tiny_overrides, tmp_path):
    overrides = [
        *tiny_overrides,
        "train.max_steps=4",
        "train.checkpoint_every_n_steps=2",
        "train.log_every_n_steps=1",
        "train.val_check_interval=2",
    ]
    first = tmp_path / "first"
    metrics = train(compose_config(overrides, first), first)
    assert metrics["global_step"] == 4
    policy_dir = first / "policy"
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (policy_dir / name).exists(), name
    assert list(policy_dir.glob("*normalizer*.safetensors")), "normalisation stats are saved"
    rows = (first / "csv" / "metrics.csv").read_text().splitlines()
    assert "train/loss" in rows[0] and len(rows) > 2

    # the exported folder alone reproduces the trained policy's actions (same weights, processors, stats)
    from omnivla.backbones.loading import load_policy

    module, datamodule = build(compose_config(overrides, tmp_path / "rebuild"))
    datamodule.setup("fit")
    batch = next(iter(datamodule.train_dataloader()))
    batch.pop("action")
    loaded, pre, post = load_policy(policy_dir)
    trained = torch.load(first / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    module.load_state_dict(trained["state_dict"])
    module.policy.eval()
    actions = []
    for policy, preprocess, postprocess in [
        (module.policy, module.preprocessor, module.postprocessor),
        (loaded, pre, post),
    ]:
        torch.manual_seed(7)
        actions.append(postprocess(policy.predict_action_chunk(preprocess(dict(batch)))))
    torch.testing.assert_close(actions[0], actions[1])

    second = tmp_path / "second"
    resumed = train(
        compose_config([*overrides, "train.max_steps=6", f"ckpt_path={first}/checkpoints/last.ckpt"], second),
        second,
    )
    assert resumed["global_step"] == 6


def test_unknown_plugin_in_config_fails_before_any_work(tiny_overrides, tmp_path):
    cfg = compose_config([*tiny_overrides, "segmenter.plugin=grounded_sam9"], tmp_path)
    with pytest.raises(UnknownPluginError, match="grounded_sam9.*full.*oracle"):
        build(cfg)


def test_dataset_without_the_sensor_stream_is_named(tiny_overrides, tmp_path):
    thermal_cls = SENSORS.get("thermal")
    if "test_lidar" not in SENSORS:
        SENSORS.register("test_lidar")(type("Lidar", (thermal_cls,), {}))
    # the synthetic dataset has thermal/mmwave/acoustic streams, not observation.sensors.test_lidar
    cfg = compose_config([*tiny_overrides, "+sensor.lidar.plugin=test_lidar"], tmp_path)
    with pytest.raises(ValueError, match=r"data.tasks: the tabletop has no task \['lidar'\]"):
        build(cfg)  # the sensors name the tasks by default; lidar has none
    cfg = compose_config(
        [*tiny_overrides, "+sensor.lidar.plugin=test_lidar", "data.tasks=[thermal]"], tmp_path
    )
    # simulated data covers every configured sensor: the new plugin's stream is generated, no data edit
    _, datamodule = build(cfg)
    assert "observation.sensors.test_lidar" in datamodule.meta.features
    # a user's dataset (data=lerobot) recorded without it names the missing stream
    plain = compose_config(tiny_overrides, tmp_path)
    source = build(plain)[1].source
    common = [o for o in tiny_overrides if not o.startswith(("data.episode", "data.dir"))]
    theirs = [*common, "data=lerobot", f"data.repo_id={source.repo_id}", f"data.root={source.root}"]
    cfg = compose_config([*theirs, "+sensor.lidar.plugin=test_lidar"], tmp_path)
    with pytest.raises(MissingStreamError, match=r"synthetic_tabletop.*observation\.sensors\.test_lidar"):
        build(cfg)


def test_nonfinite_sensor_frames_never_reach_the_model(tiny_overrides, tmp_path):
    from omnivla.perception.pipeline import SensorPipeline

    cfg = compose_config([*tiny_overrides, "sensor=all"], tmp_path)
    pipeline = SensorPipeline.from_config(cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, "rgb")
    rgb = np.full((64, 64, 3), 128, np.uint8)
    labels = np.zeros((64, 64), np.uint8)
    labels[20:40, 20:40] = 1
    raw = {}
    for name, sensor in pipeline.sensors.items():
        spec = sensor.raw_spec()
        frame = sensor.from_storage(np.random.default_rng(0).normal(size=spec.shape).astype(np.float32))
        frame.flat[::7] = np.nan
        frame.flat[3::11] = np.inf
        raw[name] = frame
        assert np.isfinite(sensor.preprocess(frame).values).all(), name
    images = pipeline.images(rgb, raw, "task", {"observation.object_labels": labels})
    assert set(images) == set(pipeline.sensors)
    for image in images.values():
        assert image.dtype == np.uint8 and (image[labels == 0] == 128).all()


def test_users_own_lerobot_dataset_by_repo_id_and_root(tiny_overrides, data_dir, tmp_path):
    """data=lerobot reads any LeRobotDataset v3 folder; here the synthetic one, addressed like a user's."""
    synthetic = compose_config(tiny_overrides, tmp_path)
    _, datamodule = build(synthetic)
    source = datamodule.source
    common = [o for o in tiny_overrides if not o.startswith(("data.episode", "data.dir"))]
    cfg = compose_config(
        [*common, "data=lerobot", f"data.repo_id={source.repo_id}", f"data.root={source.root}"], tmp_path
    )
    module, dm = build(cfg)
    dm.setup("fit")
    loss = module.training_step(next(iter(dm.train_dataloader())), 0)
    assert torch.isfinite(loss)


def test_wandb_run_is_grouped_and_tagged_by_the_config_choices(tiny_overrides, tmp_path):
    from lightning.pytorch.loggers import WandbLogger

    from omnivla.training.train import make_loggers

    overrides = [o for o in tiny_overrides if o != "logger=csv"]
    cfg = compose_config([*overrides, "sensor=mmwave", "backbone=pi0", "representation=raw"], tmp_path)
    (wandb_logger,) = [lg for lg in make_loggers(cfg) if isinstance(lg, WandbLogger)]
    init = wandb_logger._wandb_init
    assert init["group"] == "pi0-mmwave"
    assert {"backbone:pi0", "sensor:mmwave", "representation:raw", "segmenter:oracle"} <= set(init["tags"])
    assert init["name"] == "pi0-mmwave-raw" and init["mode"] == "offline"
    assert init["config"]["backbone"]["plugin"] == "pi0"  # the run's whole config goes to wandb


def test_state_dropout_hides_the_state_of_some_samples_in_training_only():
    from omnivla.training.module import OmniVLAModule, drop_state

    torch.manual_seed(0)
    state = torch.randn(2000, 6) + 3.0
    out = drop_state({"observation.state": state, "action": state}, 0.5)
    hidden = (out["observation.state"] == 0).all(dim=1)
    assert 0.45 < hidden.float().mean() < 0.55  # about half the samples, whole rows
    torch.testing.assert_close(out["observation.state"][~hidden], state[~hidden], rtol=0, atol=0)
    assert out["action"] is state  # only the state is touched

    seen = []

    class Policy(torch.nn.Module):
        def forward(self, batch):
            seen.append(batch["observation.state"].clone())
            return batch["observation.state"].sum(), {}

    module = OmniVLAModule(Policy(), lambda b: b, lambda a: a, max_steps=1, state_dropout=0.9)
    batch = {"observation.state": torch.ones(64, 4), "action": torch.ones(64, 1, 4)}
    module.train()
    module._loss(batch)
    module.eval()
    module._loss(batch)
    assert (seen[0] == 0).all(dim=1).sum() > 40 and (seen[1] == 1).all()  # never at evaluation
    with pytest.raises(ValueError, match="train.state_dropout"):
        OmniVLAModule(Policy(), None, None, max_steps=1, state_dropout=1.0)


def test_state_dropout_can_hide_only_where_the_arm_is_and_keep_its_height_and_jaw():
    from omnivla.training.module import drop_state

    torch.manual_seed(0)
    state = torch.randn(2000, 4) + 3.0  # x, y, z, opening (the tabletop's state)
    out = drop_state({"observation.state": state}, 0.5, dims=(0, 1))["observation.state"]
    hidden = (out[:, :2] == 0).all(dim=1)
    assert 0.45 < hidden.float().mean() < 0.55  # about half the samples lose x and y together
    torch.testing.assert_close(out[:, 2:], state[:, 2:], rtol=0, atol=0)  # height and jaw never hidden
    torch.testing.assert_close(out[~hidden], state[~hidden], rtol=0, atol=0)


def test_state_dropout_dims_position_is_what_the_source_declares_and_a_bad_choice_is_named(caplog):
    from types import SimpleNamespace

    from omnivla.training.train import state_dropout_dims

    inputs = {"observation.state": SimpleNamespace(shape=(4,))}
    table = SimpleNamespace(position_dims=(0, 1), repo_id="tabletop")
    recorded = SimpleNamespace(position_dims=None, repo_id="user/recorded")
    assert state_dropout_dims("position", table, inputs) == (0, 1)
    assert state_dropout_dims("all", table, inputs) is None and state_dropout_dims([3], table, inputs) == (3,)
    with caplog.at_level("WARNING"):
        assert state_dropout_dims("position", recorded, inputs) is None  # nothing declared: the whole state
    assert "user/recorded" in caplog.text and "train.state_dropout_dims=[i, ...]" in caplog.text
    for bad in ("xy", "planar", [4], [-1], 5, [0.5]):
        with pytest.raises(ValueError, match="train.state_dropout_dims"):
            state_dropout_dims(bad, table, inputs)


def test_the_tabletop_declares_its_x_y_and_an_so101_state_its_five_arm_joints(data_dir):
    """``position`` hides where the arm is and keeps the jaw: the tabletop's x/y (its state is x, y, z,
    opening, as its dataset names it), and on lerobot's own SO-101 follower all joints but the gripper."""
    from lerobot.robots.so_follower import SO101Follower, SO101FollowerConfig

    from omnivla.data.sources import arm_joint_dims, recorded_state_names, resolve_source

    cfg = compose_config([f"data.dir={data_dir}", *TINY_DATA, "sensor=thermal"])
    table = resolve_source(cfg.data, cfg.sensor)
    names = recorded_state_names(table.root)
    assert [names[i] for i in table.position_dims] == ["x", "y"]
    robot = SO101Follower(SO101FollowerConfig(port="/dev/null"))  # not connected: its features only
    joints = [k for k, v in robot.observation_features.items() if v is float]
    assert [joints[i] for i in arm_joint_dims(joints)] == [j for j in joints if not j.startswith("gripper")]
    assert len(arm_joint_dims(joints)) == 5
    assert arm_joint_dims(["x", "y", "z"]) is None and arm_joint_dims(["gripper.pos"]) is None
    assert recorded_state_names(None) == [] and recorded_state_names(data_dir / "absent") == []
