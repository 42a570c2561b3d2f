"""Generate the embedded synthetic tabletop dataset as a real LeRobotDataset v3, once, then reuse it.

The dataset folder name carries a hash of every generation setting, so a changed setting never reuses a
stale dataset. Episodes are written to a temporary folder that is renamed only when complete: an interrupted
generation leaves nothing that a later run would read.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from tqdm.auto import tqdm

from omnivla.sim.datasets import build_sensors, dataset_features, ensure_generated, spec_fingerprint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SyntheticSpec:
    """Every setting that changes the generated data."""

    tasks: tuple[str, ...] = ("thermal", "mmwave", "acoustic")
    sensors: tuple[str, ...] = ("thermal", "mmwave", "acoustic")
    episodes_per_task: int = 4
    episode_length: int = 30
    image_size: tuple[int, int] = (64, 64)
    fps: int = 10
    seed: int = 0
    #: each sensor's rig (``{plugin, **arguments}``, :func:`omnivla.sensors.rig.simulated_rigs`); a sensor
    #: not named here is simulated with its plugin's defaults
    sensor_params: dict[str, dict] = field(default_factory=dict)
    #: candidates per scene: None for the benchmark's 2 or 3 (:data:`omnivla.sim.tabletop.CANDIDATES`)
    candidates: int | None = None

    #: the simulator's modules, whose code version (with each sensor plugin's) keys the data
    simulator_modules: ClassVar[tuple[str, ...]] = ("omnivla.sim.tabletop", "omnivla.sim.scene")

    def fingerprint(self) -> str:
        return spec_fingerprint(self)


def episode_seed(spec: SyntheticSpec, repeat: int, task: str) -> int:
    """Seed of the ``repeat``-th episode of ``task``; episodes are written task-interleaved in this order."""
    return spec.seed * 100_003 + len(spec.tasks) * repeat + spec.tasks.index(task)


def generate(spec: SyntheticSpec, root: Path, repo_id: str) -> Path:
    """Write ``spec``'s episodes to ``root`` (must not exist) through LeRobotDataset's writer."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from omnivla.sim.tabletop import TabletopSim

    sensors = build_sensors(spec)
    sim = TabletopSim(
        sensors,
        image_size=spec.image_size,
        episode_length=spec.episode_length,
        fps=spec.fps,
        candidates=spec.candidates,
    )
    dataset = LeRobotDataset.create(
        repo_id=repo_id,
        fps=spec.fps,
        features=dataset_features(sensors, spec.image_size),
        root=root,
        robot_type="omnivla_tabletop",
        use_videos=False,
    )
    total = len(spec.tasks) * spec.episodes_per_task
    with tqdm(total=total, desc="synthetic episodes", unit="ep") as bar:
        for i in range(spec.episodes_per_task):
            for task in spec.tasks:
                episode = sim.run_episode(task, seed=episode_seed(spec, i, task))
                for frame in episode.frames:
                    dataset.add_frame({**frame, "task": episode.task})
                dataset.save_episode()
                bar.update()
    dataset.finalize()
    return root


def ensure_synthetic_dataset(spec: SyntheticSpec, data_dir: str | Path) -> tuple[str, Path]:
    """(repo_id, root) of the dataset for ``spec``, generating it on first use."""
    return ensure_generated(
        "synthetic_tabletop", spec.fingerprint(), data_dir, lambda tmp, rid: generate(spec, tmp, rid)
    )
