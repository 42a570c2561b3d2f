"""MuJoCo demos end to end: record -> LeRobotDataset -> train (data=mujoco) -> evaluate sim=mujoco."""

from __future__ import annotations

import json

import numpy as np
import pytest

from omnivla.eval.rollout import ExpertActor, run_trial
from omnivla.registry import SENSORS
from omnivla.sim.mujoco import so101
from omnivla.sim.mujoco.env import MujocoSim
from omnivla.sim.record import main as record_main
from omnivla.training.callbacks import export_policy
from omnivla.training.train import build
from tests.conftest import compose_config
from tests.test_eval import eval_cfg as tabletop_eval_cfg

MUJOCO_DATA = [
    "data=mujoco",
    "data.episodes_per_task=2",
    "data.episode_length=12",
    "data.image_size=[32,32]",
    "data.tasks=[thermal]",
    "data.sensors=[thermal]",
]


def test_record_command_writes_a_lerobot_dataset(tmp_path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "demos"
    root = record_main(
        [
            "task=[thermal,pick_place]",
            "episodes=1",
            "image_size=[32,32]",
            "episode_length=12",
            "cameras=[top,wrist]",
            "sensors=[thermal]",
            f"out={out}",
        ]
    )
    assert root == out and not out.with_name("demos.partial").exists()
    ds = LeRobotDataset("omnivla/demos", root=out)
    assert ds.num_episodes == 2 and ds.num_frames == 24
    features = ds.meta.features
    assert features["observation.state"]["names"] == so101.FEATURE_NAMES
    assert features["observation.images.wrist"]["shape"] == (32, 32, 3)
    assert features["observation.sensors.thermal"]["shape"] == (24, 32)
    assert {ds[0]["task"], ds[12]["task"]} >= {"pick up the cold can and put it in the bin"}
    state = ds[0]["observation.state"].numpy()
    assert np.allclose(state[:5], np.degrees(so101.HOME_RAD), atol=0.5) and state[5] > 95  # home, open
    with pytest.raises(SystemExit, match="exists"):
        record_main(["task=thermal", "episodes=1", f"out={out}"])
    with pytest.raises(SystemExit, match="unknown option.*colour"):
        record_main(["colour=red"])


@pytest.fixture(scope="module")
def mujoco_checkpoint(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("mujoco_run")
    overrides = [f"data.dir={data_dir}", *MUJOCO_DATA, "train.batch_size=2", "logger=csv"]
    module, datamodule = build(compose_config(overrides, out))
    assert datamodule is not None
    return export_policy(module, out / "policy")


def test_the_mujoco_source_declares_its_recorded_arm_joints_as_where_the_arm_is(data_dir, mujoco_checkpoint):
    """``train.state_dropout_dims=position`` on MuJoCo data hides the five arm joints, read against the names
    the recorded dataset gives its state, and keeps the gripper."""
    from omnivla.data.sources import recorded_state_names, resolve_source

    cfg = compose_config([f"data.dir={data_dir}", *MUJOCO_DATA])
    source = resolve_source(cfg.data, cfg.sensor)  # the fixture's recording, reused
    names = recorded_state_names(source.root)
    assert names == [f"{joint}.pos" for joint in so101.JOINT_NAMES]
    hidden = [names[i] for i in source.position_dims]
    assert hidden == [n for n in names if n != "gripper.pos"] and len(hidden) == 5


def eval_cfg(checkpoint, **kw):
    return tabletop_eval_cfg(
        checkpoint, **({"trials": 1, "max_steps": 10, "sim": "mujoco", "shift": None} | kw)
    )


def test_train_on_mujoco_data_then_evaluate_on_mujoco(mujoco_checkpoint, tmp_path) -> None:
    from omnivla.eval.evaluate import evaluate

    config = json.loads((mujoco_checkpoint / "config.json").read_text())
    assert config["output_features"]["action"]["shape"] == [6]
    summary = evaluate(eval_cfg(mujoco_checkpoint), tmp_path)
    assert summary["thermal"]["trials"] == 1
    trial = json.loads((tmp_path / "trials" / "thermal_000.json").read_text())
    assert trial["steps"] >= 1 and trial["nonfinite_actions"] == 0
    assert (tmp_path / "videos" / "thermal_000.mp4").stat().st_size > 0


def test_evaluate_names_mismatched_simulators(mujoco_checkpoint, tmp_path) -> None:
    from omnivla.eval.evaluate import evaluate

    with pytest.raises(ValueError, match="6 dimensions, sim=tabletop takes 4"):
        evaluate(eval_cfg(mujoco_checkpoint, sim="tabletop"), tmp_path)
    with pytest.raises(ValueError, match="sim: unknown 'gazebo'"):
        evaluate(eval_cfg(mujoco_checkpoint, sim="gazebo"), tmp_path)
    with pytest.raises(ValueError, match="shift=foam needs sim=mujoco"):
        evaluate(eval_cfg(mujoco_checkpoint, sim="tabletop", shift="foam"), tmp_path)
    with pytest.raises(ValueError, match="unknown task.*for sim=mujoco"):
        evaluate(eval_cfg(mujoco_checkpoint, task="juggle"), tmp_path)


def test_runtime_loop_drives_the_mujoco_expert() -> None:
    """The same loop as evaluation (observation -> actor -> clipped action) reaches the expert's success."""
    sim = MujocoSim({"thermal": SENSORS.build("thermal")}, image_size=(32, 32), episode_length=40)
    results = [run_trial(ExpertActor(sim), sim, "thermal", seed, max_steps=40) for seed in range(3)]
    assert all(r.success and r.right_object and r.clipped_actions == 0 for r in results), results


def test_out_of_range_and_nonfinite_actions_on_mujoco() -> None:
    class Constant:
        def __init__(self, value):
            self.value = np.asarray(value, np.float32)

        def reset(self):
            pass

        def select_action(self, observation):
            return self.value

    sim = MujocoSim({"thermal": SENSORS.build("thermal")}, image_size=(32, 32), episode_length=10)
    far = run_trial(Constant([500, 0, 0, 0, 0, 50]), sim, "thermal", 0, max_steps=4)
    assert far.clipped_actions == 4 and not far.success and far.failure.startswith("timeout")
    bad = run_trial(Constant([np.nan, 0, 0, 0, 0, 50]), sim, "thermal", 0, max_steps=4)
    assert bad.nonfinite_actions == 1 and not bad.success and "non-finite" in bad.failure
