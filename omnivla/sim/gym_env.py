"""The benchmark's tasks as gymnasium environments, so any policy (lerobot's ACT, Diffusion, SmolVLA or an
OmniVLA checkpoint) can be evaluated on them, e.g. by ``lerobot-eval`` (:mod:`omnivla.sim.lerobot_env`).

Importing this module registers ``gym_omnivla/<task>`` (the tabletop: thermal, mmwave, acoustic) and
``gym_omnivla/mujoco_<task>`` (the MuJoCo SO-101: thermal, mmwave, acoustic, pick_place; ``shift`` as an
option). Observations follow lerobot's gym conventions: ``pixels`` (one uint8 (H, W, 3) image per camera),
``agent_pos`` (the state), and ``sensors.<name>`` with each sensor's raw frame as datasets store it (float32,
e.g. the radar's (real, imag) axis), plus ``object_labels`` (the simulator's object masks, which the
``oracle`` segmenter reads). The action is the simulator's absolute command, clipped to its bounds.

The reward is the paper's task score so far (0.5 for grasping the right object first, 0.5 more for
finishing the task), so an episode's maximum reward is its task score; ``info`` carries ``is_success``,
``right_object`` (stage 1) and ``manipulation`` (the manipulation done on the first object grasped).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from omnivla.sensors.rig import build_rig

NAMESPACE = "gym_omnivla"
TABLETOP_TASKS = ("thermal", "mmwave", "acoustic")
MUJOCO_TASKS = ("thermal", "mmwave", "acoustic", "pick_place")
DEFAULT_STEPS = {"tabletop": 40, "mujoco": 80}
IMAGE_PREFIX = "observation.images."
RAW_PREFIX = "observation.sensors."
LABELS = "observation.object_labels"


def make_sim(sim: str, image_size: tuple[int, int], max_steps: int, fps: int, cameras, shift, rigs):
    """The simulator with every task sensor (``rigs``: plugin settings per sensor, defaults otherwise)."""
    rigs = {name: {"plugin": name} for name in TABLETOP_TASKS} | dict(rigs or {})
    sensors = {name: build_rig(name, rig) for name, rig in rigs.items()}
    if sim == "tabletop":
        from omnivla.sim.tabletop import TabletopSim

        if shift:
            raise ValueError(f"shift={shift} needs sim=mujoco (the tabletop has no shifted scenes)")
        return TabletopSim(sensors, image_size=image_size, episode_length=max(max_steps, 2), fps=fps)
    if sim == "mujoco":
        from omnivla.sim.mujoco.env import MujocoSim

        return MujocoSim(sensors, image_size, max(max_steps, 10), fps, cameras=tuple(cameras), shift=shift)
    raise ValueError(f"sim: unknown '{sim}'; choose tabletop or mujoco")


class OmniVLAEnv(gym.Env):
    """One benchmark task; ``reset(seed=s)`` places the objects as ``evaluate.py`` trial ``s`` does."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "thermal",
        sim: str = "tabletop",
        image_size: tuple[int, int] | int = 64,
        episode_length: int | None = None,
        fps: int = 10,
        cameras: tuple[str, ...] = ("top",),
        shift: str | None = None,
        rigs: dict[str, dict[str, Any]] | None = None,
        render_mode: str | None = "rgb_array",
    ) -> None:
        if sim not in DEFAULT_STEPS:
            raise ValueError(f"sim: unknown '{sim}'; choose tabletop or mujoco")
        tasks = TABLETOP_TASKS if sim == "tabletop" else MUJOCO_TASKS
        if task not in tasks:
            raise ValueError(f"task: unknown '{task}' for sim={sim}; choose from {', '.join(tasks)}")
        size = (image_size, image_size) if isinstance(image_size, int) else tuple(image_size)
        self.task, self.sim_name, self.render_mode = task, sim, render_mode
        #: steps before truncation (``lerobot-eval`` reads it)
        self._max_episode_steps = int(episode_length or DEFAULT_STEPS[sim])
        self.sim = make_sim(sim, size, self._max_episode_steps, fps, cameras, shift, rigs)
        self.metadata = {**self.metadata, "render_fps": fps}
        low, high = self.sim.action_bounds()
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._live = None
        self._steps = 0
        self._score = 0.0
        self.task_description = ""
        self.observation_space = self._space(self._observe(self._start(0)))

    # ---- gymnasium -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        trial = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        observation = self._observe(self._start(trial))
        return observation, self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)
        if not np.isfinite(action).all():
            raise ValueError(f"non-finite action {action.tolist()}")
        self._live.command(np.clip(action, self.action_space.low, self.action_space.high))
        self._steps += 1
        live = self._live
        self._score = max(self._score, 0.5 * live.right_object + 0.5 * live.success)
        terminated = bool(live.success)
        truncated = self._steps >= self._max_episode_steps and not terminated
        return self._observe(live.observation()), float(self._score), terminated, truncated, self._info()

    def render(self):
        return self._last_rgb

    def close(self) -> None:
        if self._live is not None:
            self._live.close()
            self._live = None

    # ---- internals ------------------------------------------------------------------------------------
    def _start(self, trial: int) -> dict[str, Any]:
        self.close()
        self._live = self.sim.start(self.task, trial)
        self._live.command(self._live.state)  # the first observation, at the home pose (as run_trial)
        self._steps, self._score = 0, 0.0
        return self._live.observation()

    def _observe(self, observation: dict[str, Any]) -> dict[str, Any]:
        sensors = self.sim.sensors
        out: dict[str, Any] = {"pixels": {}}
        for key, value in observation.items():
            if key.startswith(IMAGE_PREFIX):
                out["pixels"][key[len(IMAGE_PREFIX) :]] = np.asarray(value, dtype=np.uint8)
            elif key == "observation.state":
                out["agent_pos"] = np.asarray(value, dtype=np.float32)
            elif key.startswith(RAW_PREFIX):
                name = key[len(RAW_PREFIX) :]
                out[f"sensors.{name}"] = sensors[name].to_storage(value).astype(np.float32)
            elif key == LABELS:
                out["object_labels"] = np.asarray(value, dtype=np.uint8)
            elif key == "task":
                self.task_description = str(value)
        self._last_rgb = out["pixels"][self.sim.rgb_key[len(IMAGE_PREFIX) :]]
        return out

    def _info(self) -> dict[str, Any]:
        live = self._live
        return {
            "is_success": bool(live.success),
            "right_object": bool(live.right_object),
            "manipulation": bool(live.manipulation_done),
            "task_score": float(self._score),
        }

    @staticmethod
    def _space(observation: dict[str, Any]) -> spaces.Dict:
        def box(value: np.ndarray) -> spaces.Box:
            if value.dtype == np.uint8:
                return spaces.Box(0, 255, value.shape, dtype=np.uint8)
            return spaces.Box(-np.inf, np.inf, value.shape, dtype=np.float32)

        pixels = spaces.Dict({k: box(v) for k, v in observation["pixels"].items()})
        return spaces.Dict({"pixels": pixels, **{k: box(v) for k, v in observation.items() if k != "pixels"}})


def register_tasks() -> None:
    """``gym_omnivla/<task>`` (tabletop) and ``gym_omnivla/mujoco_<task>``; idempotent."""
    for task in TABLETOP_TASKS:
        _register(f"{NAMESPACE}/{task}", {"task": task, "sim": "tabletop"}, DEFAULT_STEPS["tabletop"])
    for task in MUJOCO_TASKS:
        _register(f"{NAMESPACE}/mujoco_{task}", {"task": task, "sim": "mujoco"}, DEFAULT_STEPS["mujoco"])


def _register(env_id: str, kwargs: dict, steps: int) -> None:
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=f"{__name__}:OmniVLAEnv", kwargs=kwargs, max_episode_steps=steps)


register_tasks()
