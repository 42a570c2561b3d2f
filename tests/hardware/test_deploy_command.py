"""`python deploy.py`: a checkpoint drives the MuJoCo SO-101 through lerobot's Robot interface and the
simulated sensor streams at the control rate, within the safety limits, and a stale stream stops the arm."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from omnivla.hardware.commands import deploy_command, safety_limits
from omnivla.hardware.sim_robot import MujocoSO101
from tests.conftest import CONF
from tests.helpers.sampling import count_sampling


def deploy_cfg(checkpoint, *overrides: str):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("deploy", overrides=[f"checkpoint={checkpoint}", "duration_s=2", *overrides])


@pytest.fixture(scope="module")
def mujoco_policy(data_dir, tmp_path_factory):
    from omnivla.training.callbacks import export_policy
    from omnivla.training.train import build
    from tests.conftest import compose_config
    from tests.sim.test_mujoco_pipeline import MUJOCO_DATA

    out = tmp_path_factory.mktemp("deploy_run")
    module, _ = build(compose_config([f"data.dir={data_dir}", *MUJOCO_DATA, "logger=csv"], out))
    return export_policy(module, out / "policy")


@pytest.fixture
def sent(monkeypatch):
    actions: list[np.ndarray] = []
    original = MujocoSO101.send_action

    def send(self, action):
        actions.append(np.asarray(list(action.values()), dtype=np.float32))
        return original(self, action)

    monkeypatch.setattr(MujocoSO101, "send_action", send)
    return actions


def test_the_checkpoint_drives_the_simulated_arm_within_the_limits(mujoco_policy, sent, tmp_path):
    cfg = deploy_cfg(mujoco_policy)
    result = deploy_command(cfg, tmp_path)
    assert result["ticks"] == 20 and result["stopped"] is None and len(sent) == 20
    assert {"Calibrate", "Segment", "ComposeMasked", "policy"} <= set(result["stages"])
    assert set(result["outcome"]) == {"success", "right_object", "manipulation_done"}
    assert json.loads((tmp_path / "deploy.json").read_text())["ticks"] == 20
    ticks = (tmp_path / "ticks.csv").read_text().splitlines()
    assert ticks[0] == "tick,read_ms,tick_ms" and len(ticks) == 21
    chunks = (tmp_path / "chunks.csv").read_text().splitlines()
    assert chunks[0].startswith("chunk,delay_ticks,") and "policy_ms" in chunks[0]
    assert len(chunks) == result["chunks"] + 1
    low, high = safety_limits(cfg, 6).low, safety_limits(cfg, 6).high
    actions = np.stack(sent)
    assert np.all(actions >= low - 1e-4) and np.all(actions <= high + 1e-4)
    assert np.all(np.abs(np.diff(actions, axis=0)) <= np.asarray(cfg.max_step) + 1e-4)


def test_deploy_runs_the_checkpoints_n_action_steps_unless_told_and_names_a_bad_one(mujoco_policy, tmp_path):
    config = json.loads((mujoco_policy / "config.json").read_text())
    ran = deploy_command(deploy_cfg(mujoco_policy, "duration_s=0.5"), tmp_path)
    assert ran["n_action_steps"] == config["n_action_steps"] and ran["stopped"] is None
    ran = deploy_command(deploy_cfg(mujoco_policy, "duration_s=0.5", "n_action_steps=1"), tmp_path)
    assert ran["n_action_steps"] == 1 and ran["stopped"] is None
    too_many = config["chunk_size"] + 1
    with pytest.raises(ValueError, match=rf"n_action_steps must be an integer from 1 to .* got {too_many}"):
        deploy_command(deploy_cfg(mujoco_policy, f"n_action_steps={too_many}"), tmp_path)


def test_deploy_draws_each_chunk_in_denoising_steps_and_names_a_bad_count(
    mujoco_policy, tmp_path, monkeypatch
):
    chunks, passes = count_sampling(monkeypatch)
    default = json.loads((mujoco_policy / "config.json").read_text())["num_steps"]
    for override, steps in ((None, default), ("denoising_steps=2", 2)):
        chunks.clear()
        passes.clear()
        ran = deploy_command(deploy_cfg(mujoco_policy, "duration_s=1", *filter(None, [override])), tmp_path)
        assert ran["denoising_steps"] == steps and ran["stopped"] is None
        assert len(chunks) >= ran["chunks"] >= 1 and len(passes) == steps * len(chunks)
    with pytest.raises(ValueError, match=r"denoising_steps must be an integer of at least 1, got 0"):
        deploy_command(deploy_cfg(mujoco_policy, "denoising_steps=0"), tmp_path)


def test_real_time_chunking_on_the_simulated_arm(mujoco_policy, sent, tmp_path):
    result = deploy_command(deploy_cfg(mujoco_policy, "rtc.enabled=true", "duration_s=1.5"), tmp_path)
    assert result["rtc"] and result["stopped"] is None and result["ticks"] == 15 and result["chunks"] >= 2


def test_a_stale_sensor_stream_stops_the_arm_where_it_is(mujoco_policy, sent, tmp_path):
    # one thermal frame per 10 s: fresh for the first ticks, then older than the limit
    cfg = deploy_cfg(mujoco_policy, "robot.sensor_hz={thermal: 0.1}", "max_age_s=1.5", "duration_s=3")
    result = deploy_command(cfg, tmp_path)
    assert result["stopped"].startswith("stream 'observation.sensors.thermal' is stale")
    assert 2 <= result["ticks"] < 30
    np.testing.assert_array_equal(sent[-1], sent[-2])  # the last command repeated: the arm holds


def test_deploy_configuration_errors_name_the_key(tmp_path):
    cfg = deploy_cfg("unused", "max_step=[5,5,5,5,5]")
    with pytest.raises(ValueError, match=r"max_step: 5 values for the robot's 6 motors"):
        safety_limits(cfg, 6)
    cfg = deploy_cfg("unused", "+limits={low: [0,0,0,0,0,0], high: [0,1,1,1,1,1]}")
    with pytest.raises(ValueError, match="low < high"):
        safety_limits(cfg, 6)
