"""The benchmark as gymnasium environments and a lerobot env type: the same trials as evaluate.py, and
lerobot-eval runs lerobot's own ACT (trained by lerobot-train on a recorded MuJoCo dataset) and an OmniVLA
checkpoint on them."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import omnivla.sim.gym_env  # noqa: F401  (registers the tasks)
from omnivla.eval.rollout import ExpertActor, run_trial
from omnivla.sim.tabletop import TASKS
from tests.helpers import warm

BIN = Path(sys.executable).parent
OFFLINE = os.environ | {"HF_HUB_OFFLINE": "1"}


def _expert_in_env(task: str, seed: int, steps: int | None = None) -> dict:
    env = gym.make(f"gym_omnivla/{task}")
    observation, info = env.reset(seed=seed)
    plan = env.unwrapped.sim.expert_trajectory(task, seed)
    rewards = []
    for t in range(1, (steps or env.unwrapped._max_episode_steps) + 1):
        observation, reward, terminated, truncated, info = env.step(plan[min(t, len(plan) - 1)])
        rewards.append(reward)
        if terminated or truncated:
            break
    env.close()
    return info | {"max_reward": max(rewards), "rewards": rewards}


@pytest.mark.parametrize("task", TASKS)
def test_the_env_scores_a_trial_as_evaluate_does(task):
    """The scripted expert through the env and through evaluate.py's runtime loop: the same outcome, and
    the maximum reward is the paper's task score; stopped after the grasp, half of it."""
    env = gym.make(f"gym_omnivla/{task}").unwrapped
    for seed in (0, 1):
        in_env = _expert_in_env(task, seed)
        trial = run_trial(ExpertActor(env.sim), env.sim, task, seed, env._max_episode_steps)
        assert in_env["is_success"] == trial.success and in_env["right_object"] == trial.right_object
        assert in_env["max_reward"] == trial.score == in_env["task_score"] == 1.0
        assert in_env["rewards"] == sorted(in_env["rewards"])  # the score so far never drops
        grasped = in_env["rewards"].index(0.5) + 1  # steps until the right object is held, not yet placed
        partial = _expert_in_env(task, seed, steps=grasped)
        trial = run_trial(ExpertActor(env.sim), env.sim, task, seed, grasped)
        assert partial["right_object"] and not partial["is_success"]
        assert partial["max_reward"] == trial.score == 0.5


def test_observations_follow_lerobots_gym_conventions():
    env = gym.make("gym_omnivla/mmwave")
    check_env(env.unwrapped, skip_render_check=True)
    observation, _ = env.reset(seed=4)
    assert set(observation["pixels"]) == {"top"} and observation["pixels"]["top"].dtype == np.uint8
    assert observation["agent_pos"].shape == (4,)
    radar = env.unwrapped.sim.sensors["mmwave"]
    live = env.unwrapped._live
    stored = observation["sensors.mmwave"]
    assert stored.dtype == np.float32 and stored.shape == tuple(radar.raw_spec().shape)
    np.testing.assert_array_equal(stored, radar.to_storage(live.observation()["observation.sensors.mmwave"]))
    np.testing.assert_array_equal(radar.as_native(stored), radar.from_storage(stored))  # a stored frame
    assert env.unwrapped.task_description == "open the box that has something inside"


def test_unknown_task_or_sim_is_named():
    with pytest.raises(ValueError, match="task: unknown 'pick_place' for sim=tabletop"):
        gym.make("gym_omnivla/thermal", task="pick_place")
    with pytest.raises(ValueError, match="sim: unknown"):
        gym.make("gym_omnivla/thermal", sim="isaac")


def _run(command: list[str], cwd: Path) -> str:
    done = warm.run(command, capture_output=True, text=True, timeout=900, env=OFFLINE, cwd=cwd)
    log = done.stdout + done.stderr
    assert done.returncode == 0, f"{' '.join(command)}\n{log[-4000:]}"
    return log


def _lerobot_eval(policy: Path, out: Path, *env_args: str) -> dict:
    _run(
        [
            str(BIN / "lerobot-eval"),
            "--env.discover_packages_path=omnivla.sim.lerobot_env",
            "--env.type=omnivla",
            *env_args,
            f"--policy.path={policy}",
            "--policy.device=cpu",
            "--eval.n_episodes=2",
            "--eval.batch_size=1",
            f"--output_dir={out}",
        ],
        out.parent,
    )
    return json.loads((out / "eval_info.json").read_text())["overall"]


def test_lerobot_eval_runs_act_trained_by_lerobot_train_on_a_recorded_mujoco_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from omnivla.data.lerobot_view import write_view

    record = [
        sys.executable,
        "-m",
        "omnivla.sim.record",
        "task=thermal",
        "episodes=2",
        f"out={tmp_path / 'so101'}",
    ]
    _run(record, Path.cwd())
    view = write_view(
        LeRobotDataset("me/so101", root=tmp_path / "so101"), [], "rgb", tmp_path / "rgb", "me/rgb", False
    )
    _run(
        [
            str(BIN / "lerobot-train"),
            "--dataset.repo_id=me/rgb",
            f"--dataset.root={view.root}",
            "--policy.type=act",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--policy.pretrained_backbone_weights=null",
            "--steps=2",
            "--batch_size=2",
            "--save_freq=2",
            "--num_workers=0",
            "--wandb.enable=false",
            f"--output_dir={tmp_path / 'act'}",
        ],
        tmp_path,
    )
    act = tmp_path / "act" / "checkpoints" / "last" / "pretrained_model"
    overall = _lerobot_eval(
        act, tmp_path / "eval", "--env.task=thermal", "--env.sim=mujoco", "--env.image_size=96"
    )
    assert overall["n_episodes"] == 2
    assert 0.0 <= overall["avg_max_reward"] <= 1.0 and 0.0 <= overall["pc_success"] <= 100.0


def test_lerobot_eval_runs_an_omnivla_checkpoint_from_raw_sensor_frames(data_dir, tmp_path):
    from omnivla.training.callbacks import export_policy
    from omnivla.training.train import build
    from tests.conftest import TINY_DATA, compose_config

    overrides = [
        f"data.dir={data_dir}",
        *TINY_DATA,
        "train.batch_size=2",
        "logger=csv",
        "+sensor.mmwave.plugin=mmwave",
    ]
    module, _ = build(compose_config(overrides, tmp_path))
    folder = export_policy(module, tmp_path / "policy")
    overall = _lerobot_eval(folder, tmp_path / "eval", "--env.task=mmwave")
    assert overall["n_episodes"] == 2
