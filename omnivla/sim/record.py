"""``python -m omnivla.sim.record task=thermal episodes=100``: MuJoCo expert demonstrations, recorded.

The output is a LeRobotDataset v3.

Writes the cameras (``observation.images.<camera>``), the raw sensor streams (``observation.sensors.<name>``,
storage format), the top camera's candidate labels (for the ``oracle`` segmenter), the joint state and the
joint-target actions (degrees, gripper percent), one task string per episode. Only episodes the expert
completes are kept (failures are counted and the next seed is drawn), so the data are demonstrations.
Options (``key=value``): task (a task, a list ``[thermal,mmwave]`` or ``all`` with pick_place), episodes
(per task), shift, cameras, image_size, episode_length, fps, seed, sensors, out (default
``data/so101_<hash>``). ``data=mujoco`` in ``train.py`` generates the same way on first use.
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from omegaconf import OmegaConf
from tqdm.auto import tqdm

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MujocoSpec:
    """Every setting that changes the recorded data."""

    tasks: tuple[str, ...] = ("thermal", "mmwave", "acoustic")
    sensors: tuple[str, ...] = ("thermal", "mmwave", "acoustic")
    episodes_per_task: int = 4
    episode_length: int = 60
    image_size: tuple[int, int] = (96, 96)
    cameras: tuple[str, ...] = ("top",)
    shift: str | None = None
    fps: int = 10
    seed: int = 0
    #: each sensor's rig (``{plugin, **arguments}``); a sensor not named here has its plugin's defaults
    sensor_params: dict[str, dict] = field(default_factory=dict)

    simulator_modules: ClassVar[tuple[str, ...]] = ("omnivla.sim.mujoco", "omnivla.sim.scene")

    def fingerprint(self) -> str:
        from omnivla.sim.datasets import spec_fingerprint

        return spec_fingerprint(self)


def dataset_features(sim) -> dict[str, dict]:
    from omnivla.sim.datasets import dataset_features as features
    from omnivla.sim.mujoco import so101
    from omnivla.sim.mujoco.env import camera_key

    cameras = [camera_key(c) for c in sim.cameras]
    return features(sim.sensors, sim.image_size, cameras, so101.FEATURE_NAMES)


def make_sim(spec: MujocoSpec):
    from omnivla.sim.datasets import build_sensors
    from omnivla.sim.mujoco.env import MujocoSim

    return MujocoSim(
        build_sensors(spec),
        spec.image_size,
        spec.episode_length,
        spec.fps,
        cameras=spec.cameras,
        shift=spec.shift,
    )


def record(spec: MujocoSpec, root: Path, repo_id: str) -> dict[str, int]:
    """Write ``spec``'s demonstrations to ``root`` (must not exist); returns failed expert runs per task."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    sim = make_sim(spec)
    dataset = LeRobotDataset.create(
        repo_id=repo_id,
        fps=spec.fps,
        features=dataset_features(sim),
        root=root,
        robot_type="so101_mujoco",
        use_videos=False,
    )
    failed = dict.fromkeys(spec.tasks, 0)
    next_seed = {task: spec.seed * 100_003 for task in spec.tasks}
    with tqdm(total=len(spec.tasks) * spec.episodes_per_task, desc="so101 demonstrations", unit="ep") as bar:
        for _ in range(spec.episodes_per_task):
            for task in spec.tasks:
                for _ in range(50):
                    episode = sim.run_episode(task, next_seed[task])
                    next_seed[task] += 1
                    if episode.success:
                        break
                    failed[task] += 1
                else:
                    raise RuntimeError(
                        f"the {task} expert failed 50 episodes in a row; see the scene's reach"
                    )
                for frame in episode.frames:
                    dataset.add_frame({**frame, "task": episode.task})
                dataset.save_episode()
                bar.update()
    dataset.finalize()
    done = len(spec.tasks) * spec.episodes_per_task
    for task, n in failed.items():
        rate = spec.episodes_per_task / (spec.episodes_per_task + n)
        log.info("expert %s: %d failed episodes skipped (success %.0f%%)", task, n, 100 * rate)
    log.info("recorded %d episodes into %s", done, root)
    return failed


def ensure_mujoco_dataset(spec: MujocoSpec, data_dir: str | Path) -> tuple[str, Path]:
    """(repo_id, root) of the demonstrations for ``spec``, recorded on first use and reused after."""
    from omnivla.sim.datasets import ensure_generated

    return ensure_generated("so101", spec.fingerprint(), data_dir, lambda tmp, rid: record(spec, tmp, rid))


def spec_from_config(cfg) -> MujocoSpec:
    """A ``MujocoSpec`` from ``conf/data/mujoco.yaml``'s keys (or the command line's)."""
    from omnivla.sim.mujoco.scenes import TASKS

    tasks = cfg.get("tasks", ["thermal", "mmwave", "acoustic"])
    tasks = [tasks] if isinstance(tasks, str) else list(tasks)
    tasks = list(TASKS) if tasks == ["all"] else tasks
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise ValueError(f"tasks: unknown {unknown}; tasks: {', '.join(TASKS)} (or all)")
    params = cfg.get("sensor_params") or {}
    return MujocoSpec(
        tasks=tuple(tasks),
        sensors=tuple(cfg.get("sensors", ["thermal", "mmwave", "acoustic"])),
        episodes_per_task=int(cfg.get("episodes_per_task", 4)),
        episode_length=int(cfg.get("episode_length", 60)),
        image_size=tuple(int(v) for v in cfg.get("image_size", [96, 96])),
        cameras=tuple(cfg.get("cameras", ["top"])),
        shift=cfg.get("shift"),
        fps=int(cfg.get("fps", 10)),
        seed=int(cfg.get("seed", 0)),
        sensor_params=OmegaConf.to_container(params, resolve=True)
        if OmegaConf.is_config(params)
        else dict(params),
    )


def main(argv: list[str] | None = None) -> Path:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args = OmegaConf.from_dotlist(list(sys.argv[1:] if argv is None else argv))
    known = {
        "task",
        "episodes",
        "shift",
        "cameras",
        "image_size",
        "episode_length",
        "fps",
        "seed",
        "sensors",
        "out",
    }
    unknown = sorted(set(args) - known)
    if unknown:
        raise SystemExit(f"unknown option(s) {unknown}; options: {', '.join(sorted(known))}")
    cfg = OmegaConf.create({k: v for k, v in args.items() if k not in ("task", "episodes", "out")})
    cfg.tasks = args.get("task", "all")
    cfg.episodes_per_task = args.get("episodes", 10)
    spec = spec_from_config(cfg)
    if args.get("out"):
        root = Path(args.out).expanduser().resolve()
        if root.exists():
            raise SystemExit(f"out: {root} exists; choose a new folder (a dataset is never overwritten)")
        from omnivla.files import write_aside

        write_aside(root, lambda tmp: record(spec, tmp, f"omnivla/{root.name}"))
    else:
        _, root = ensure_mujoco_dataset(spec, "data")
    print(f"dataset: {root}")
    return root


if __name__ == "__main__":
    main()
