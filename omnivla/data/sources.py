"""Which LeRobotDataset a run reads: the embedded synthetic tabletop or the MuJoCo demonstrations (both
simulated on first use with the run's sensor rigs, then reused), or the user's own."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from omnivla.data.augment import PlanarFrame
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from omnivla.paths import user_path
from omnivla.registry import DATA_SOURCES
from omnivla.sensors.rig import simulated_rigs
from omnivla.sensors.scene import WORKSPACE


@dataclass
class DatasetSource:
    """Where the LeRobotDataset lives: a repo id, optionally with a local root (and, for simulated data,
    the rigs it was simulated with)."""

    repo_id: str
    root: Path | None = None
    revision: str | None = None
    #: simulated data: each sensor's rig (:mod:`omnivla.sensors.rig`); evaluation simulates the same ones
    rigs: dict[str, dict] | None = None
    #: a top camera over a planar table with actions in its x/y (the tabletop): the frame that planar shift
    #: augmentation needs (:mod:`omnivla.data.augment`); None where that does not hold
    planar_frame: PlanarFrame | None = None
    #: the state indices that say where the arm is, not whether it grips: what
    #: ``train.state_dropout_dims=position`` hides (the tabletop's x/y; MuJoCo's and a local SO-101
    #: recording's arm joints); None where the source does not know them
    position_dims: tuple[int, ...] | None = None


def sensor_rigs(data_cfg: DictConfig, sensor_cfg: DictConfig | None) -> tuple[tuple[str, ...], dict]:
    """(names, rigs) of the sensors a simulator records: ``data.sensors`` and the configured ones, each
    with its configured rig (board, camera model, geometry) and ``data.sensor_params`` on top."""
    configured = OmegaConf.to_container(sensor_cfg, resolve=True) if sensor_cfg is not None else {}
    names = list(data_cfg.get("sensors") or [])
    names += [name for name in configured if name not in names]
    params = data_cfg.get("sensor_params") or {}
    params = OmegaConf.to_container(params, resolve=True) if OmegaConf.is_config(params) else dict(params)
    return tuple(names), simulated_rigs(configured, names, params)


def resolve_source(data_cfg: DictConfig, sensor_cfg: DictConfig | None = None) -> DatasetSource:
    """The LeRobotDataset to train on, from the ``data.kind`` registered in ``DATA_SOURCES``;
    ``sensor_cfg`` (the run's ``sensor`` group) sets the simulated rigs."""
    return DATA_SOURCES.get(str(data_cfg.kind))(data_cfg, sensor_cfg)


@DATA_SOURCES.register("synthetic")
def synthetic_source(data_cfg: DictConfig, sensor_cfg: DictConfig | None) -> DatasetSource:
    """The embedded tabletop, simulated on first use with the configured rigs."""
    from omnivla.sim.tabletop import TASKS, check_candidates

    unknown = [t for t in data_cfg.tasks if t not in TASKS]
    if unknown:
        raise ValueError(
            f"data.tasks: the tabletop has no task {unknown} (its tasks: {', '.join(TASKS)}); data.tasks "
            f"defaults to the configured sensors' names, so a sensor without a task of its own needs "
            f"data.tasks=[...] set to the tasks to train on"
        )
    sensors, rigs = sensor_rigs(data_cfg, sensor_cfg)
    spec = SyntheticSpec(
        tasks=tuple(data_cfg.tasks),
        sensors=sensors,
        episodes_per_task=data_cfg.episodes_per_task,
        episode_length=data_cfg.episode_length,
        image_size=tuple(data_cfg.image_size),
        fps=data_cfg.fps,
        seed=data_cfg.seed,
        sensor_params=rigs,
        candidates=check_candidates(data_cfg.get("candidates"), "data.candidates"),
    )
    repo_id, root = ensure_synthetic_dataset(spec, user_path(data_cfg.dir, "data.dir"))
    frame = tabletop_frame(spec.image_size)
    return DatasetSource(
        repo_id=repo_id, root=root, rigs=rigs, planar_frame=frame, position_dims=tuple(frame.xy_dims)
    )


def tabletop_frame(image_size: tuple[int, int]) -> PlanarFrame:
    """The tabletop's top camera: an orthographic view of the workspace, rows running against y; state and
    action are (x, y, z, opening)."""
    height, width = image_size
    return PlanarFrame(
        metres_per_px=(
            (WORKSPACE.xmax - WORKSPACE.xmin) / width,
            -(WORKSPACE.ymax - WORKSPACE.ymin) / height,
        ),
        xy_dims=(0, 1),
    )


@DATA_SOURCES.register("mujoco")
def mujoco_source(data_cfg: DictConfig, sensor_cfg: DictConfig | None) -> DatasetSource:
    """The MuJoCo SO-101 experts' demonstrations, recorded on first use with the configured rigs."""
    from dataclasses import replace

    from omnivla.sim.mujoco.so101 import FEATURE_NAMES
    from omnivla.sim.record import ensure_mujoco_dataset, spec_from_config

    sensors, rigs = sensor_rigs(data_cfg, sensor_cfg)
    spec = replace(spec_from_config(data_cfg), sensors=sensors, sensor_params=rigs)
    repo_id, root = ensure_mujoco_dataset(spec, user_path(data_cfg.dir, "data.dir"))
    return DatasetSource(repo_id=repo_id, root=root, rigs=rigs, position_dims=arm_joint_dims(FEATURE_NAMES))


def arm_joint_dims(state_names: list[str]) -> tuple[int, ...] | None:
    """The state indices of an arm's joints, all but the gripper's (lerobot's SO-100/SO-101 state:
    ``shoulder_pan.pos`` ... ``wrist_roll.pos``, ``gripper.pos``): where the arm is, not whether it grips.
    None where no dimension names a gripper."""
    is_gripper = ["gripper" in str(name).lower() for name in state_names]
    if not any(is_gripper) or all(is_gripper):
        return None
    return tuple(i for i, gripper in enumerate(is_gripper) if not gripper)


def recorded_state_names(root: Path | None) -> list[str]:
    """``observation.state``'s names in a local LeRobotDataset's ``meta/info.json`` ([] when not known)."""
    import json

    info = root / "meta" / "info.json" if root is not None else None
    if info is None or not info.is_file():
        return []
    state = json.loads(info.read_text()).get("features", {}).get("observation.state", {})
    names = state.get("names") or []
    return list(names.get("motors", [])) if isinstance(names, dict) else list(names)


@DATA_SOURCES.register("lerobot")
def lerobot_source(data_cfg: DictConfig, sensor_cfg: DictConfig | None) -> DatasetSource:
    """The user's own LeRobotDataset: a hub repo id, or a local copy under ``data.root``."""
    if not data_cfg.get("repo_id"):
        raise ValueError("data=lerobot needs data.repo_id (and data.root for a local copy)")
    root = Path(user_path(data_cfg.root, "data.root")) if data_cfg.get("root") else None
    return DatasetSource(
        repo_id=data_cfg.repo_id,
        root=root,
        revision=data_cfg.get("revision"),
        position_dims=arm_joint_dims(recorded_state_names(root)),
    )
