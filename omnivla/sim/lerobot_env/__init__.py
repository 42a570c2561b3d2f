"""The benchmark as a lerobot environment type, ``--env.type=omnivla``, so that ``lerobot-eval`` evaluates any
lerobot policy on it:

``lerobot-eval --env.discover_packages_path=omnivla.sim.lerobot_env --env.type=omnivla --env.task=thermal
--policy.path=<policy folder> --eval.n_episodes=25 --eval.batch_size=1``. Importing this package also
registers OmniVLA's policy types and its sensor processor step, so an OmniVLA policy folder needs no other
flag (lerobot 0.6.1 re-reads ``--policy.*`` arguments after loading plugins and rejects
``--policy.discover_packages_path`` beside ``--policy.path``).

lerobot-eval's ``pc_success`` is the paper's success rate and ``avg_max_reward`` its task score (the reward
is the task score so far, :mod:`omnivla.sim.gym_env`); stage 1 (the right object grasped first) is
``2 * task score - success rate``. ``--env.sim=mujoco`` runs the MuJoCo SO-101 (``--env.shift=...``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

import omnivla_plugins.backbones.pi0.configuration_omnivla_pi0  # noqa: F401  (policy types, sensor step)
import omnivla_plugins.backbones.smolvla.configuration_omnivla_smolvla  # noqa: F401
from omnivla.sim.gym_env import DEFAULT_STEPS, NAMESPACE

STATE_DIMS = {"tabletop": 4, "mujoco": 6}
ACTION_DIMS = {"tabletop": 4, "mujoco": 6}


@EnvConfig.register_subclass("omnivla")
@dataclass
class OmniVLAEnvConfig(EnvConfig):
    task: str | None = "thermal"
    fps: int = 10
    sim: str = "tabletop"
    image_size: int = 64
    episode_length: int | None = None
    shift: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.sim not in DEFAULT_STEPS:
            raise ValueError(f"env.sim: unknown '{self.sim}'; choose tabletop or mujoco")
        size = (self.image_size, self.image_size, 3)
        self.features = {
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIMS[self.sim],)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIMS[self.sim],)),
            "pixels/top": PolicyFeature(type=FeatureType.VISUAL, shape=size),
        }
        self.features_map = {
            "action": "action",
            "agent_pos": "observation.state",
            "pixels/top": "observation.images.top",
        }

    @property
    def package_name(self) -> str:
        """Imported by lerobot when the task is not registered yet (it registers them)."""
        return "omnivla.sim.gym_env"

    @property
    def gym_id(self) -> str:
        return f"{NAMESPACE}/{self.task}" if self.sim == "tabletop" else f"{NAMESPACE}/mujoco_{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        steps = self.episode_length or DEFAULT_STEPS[self.sim]
        kwargs = {"image_size": self.image_size, "fps": self.fps, "episode_length": steps}
        if self.shift:
            kwargs["shift"] = self.shift
        return kwargs | {"max_episode_steps": steps}
