"""The record and deploy commands' devices from their Hydra configs: lerobot robots and teleoperators
configured as lerobot configures them (``robot.type`` and that type's fields, decoded by draccus into
lerobot's own config classes), the sensor plugins (``sensor=``, as in training) and their drivers
(``drivers.<sensor>``)."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig

from omnivla.config_utils import plain
from omnivla.hardware.arm import SensorArm
from omnivla.hardware.sources import build_streams


def _import_device_modules(package: str) -> None:
    """Import every device module of a lerobot package (``lerobot.robots``), so its config types register;
    one whose optional dependencies are missing is skipped."""
    module = importlib.import_module(package)
    for info in pkgutil.iter_modules(module.__path__):
        try:
            importlib.import_module(f"{package}.{info.name}")
        except Exception:  # noqa: S112 - a device whose SDK is not installed cannot be configured anyway
            continue


def decode_device(base, package: str, cfg: Mapping[str, Any], key: str):
    """``cfg`` (``type`` + fields) as lerobot's config class of that type; errors name ``key``."""
    import draccus

    import omnivla.hardware.sim_robot  # noqa: F401  (registers omnivla_mujoco_so101, omnivla_expert)

    raw = dict(cfg)
    if "type" not in raw:
        raise ValueError(
            f"{key}.type: missing (e.g. {key}.type=so101_{'follower' if key == 'robot' else 'leader'})"
        )
    try:
        return draccus.decode(base, raw)
    except draccus.utils.DecodingError as exc:
        if "choice class" not in str(exc):
            raise ValueError(f"{key}: {exc}") from exc
    _import_device_modules(package)  # a lerobot device type whose module is not imported yet
    try:
        return draccus.decode(base, raw)
    except draccus.utils.DecodingError as exc:
        raise ValueError(f"{key}: {exc}") from exc


def make_robot(cfg: Mapping[str, Any], rigs: Mapping[str, Any] | None = None):
    """A lerobot ``Robot``; the simulated one gets the run's sensor rigs unless its config names some."""
    from lerobot.robots import RobotConfig

    from omnivla.hardware.sim_robot import MujocoSO101, MujocoSO101Config

    config = decode_device(RobotConfig, "lerobot.robots", cfg, "robot")
    if isinstance(config, MujocoSO101Config):
        if not config.sensors and rigs:
            config.sensors = {name: dict(rig) for name, rig in rigs.items()}
        return MujocoSO101(config)
    from lerobot.robots.utils import make_robot_from_config

    return make_robot_from_config(config)


def make_teleop(cfg: Mapping[str, Any]):
    from lerobot.teleoperators import TeleoperatorConfig

    from omnivla.hardware.sim_robot import ScriptedExpert, ScriptedExpertConfig

    config = decode_device(TeleoperatorConfig, "lerobot.teleoperators", cfg, "teleop")
    if isinstance(config, ScriptedExpertConfig):
        return ScriptedExpert(config)
    from lerobot.teleoperators.utils import make_teleoperator_from_config

    return make_teleoperator_from_config(config)


def sensor_rigs(sensor_cfg) -> dict[str, dict[str, Any]]:
    """``sensor=`` as plain rigs (``{name: {plugin, **arguments}}``)."""
    rigs = plain(sensor_cfg or {})
    return {name: {"plugin": name, **(rig or {})} for name, rig in rigs.items()}


def make_arm(
    robot_cfg: Mapping[str, Any] | DictConfig,
    rigs: Mapping[str, Mapping[str, Any]],
    drivers_cfg: Mapping[str, Any] | DictConfig,
    max_age_s: float | Mapping[str, float],
) -> SensorArm:
    """The robot, a plugin per rig and a stream per plugin from ``drivers``."""
    from omnivla.sensors.rig import build_rig

    robot = make_robot(plain(robot_cfg), rigs)
    plugins = {name: build_rig(name, rig) for name, rig in rigs.items()}
    streams = build_streams(plain(drivers_cfg or {}), plugins, robot)
    max_age = plain(max_age_s)
    return SensorArm(robot, streams, plugins, max_age)
