"""Generate the embedded synthetic tabletop dataset as a real LeRobotDataset v3, once, then reuse it.

The dataset folder name carries a hash of every generation setting, so a changed setting never reuses a
stale dataset. Episodes are written to a temporary folder that is renamed only when complete: an interrupted
generation leaves nothing that a later run would read.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import shutil
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

from tqdm.auto import tqdm

from omnivla.perception.segmenter import OBJECT_LABELS_KEY
from omnivla.sensors.rig import build_rig, code_version

log = logging.getLogger(__name__)

RGB_KEY = "observation.images.top"
STATE_NAMES = ["x", "y", "z", "gripper"]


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

    #: the simulator's modules, whose code version (with each sensor plugin's) keys the data
    simulator_modules: ClassVar[tuple[str, ...]] = ("omnivla.sim.tabletop", "omnivla.sim.scene")

    def fingerprint(self) -> str:
        return spec_fingerprint(self)


def spec_fingerprint(spec) -> str:
    """Short hash of every field of a generation spec (a dataclass) and of the version of the code that
    simulates it (sensor plugins and simulator): the dataset folder's name tag."""
    plugins = [str(spec.sensor_params.get(n, {}).get("plugin", n)) for n in spec.sensors]
    code = code_version(plugins, spec.simulator_modules)
    blob = json.dumps({**asdict(spec), "code": code}, sort_keys=True, default=list)
    return hashlib.sha1(blob.encode()).hexdigest()[:10]


def episode_seed(spec: SyntheticSpec, repeat: int, task: str) -> int:
    """Seed of the ``repeat``-th episode of ``task``; episodes are written task-interleaved in this order."""
    return spec.seed * 100_003 + len(spec.tasks) * repeat + spec.tasks.index(task)


def dataset_features(
    sensors: dict,
    image_size: tuple[int, int],
    cameras: Sequence[str] = (RGB_KEY,),
    state_names: Sequence[str] = STATE_NAMES,
) -> dict[str, dict]:
    """LeRobotDataset feature spec of a simulator's episodes: cameras, state, action (same names), object
    labels, raw sensor streams."""
    h, w = image_size
    n = len(state_names)
    features = {
        key: {"dtype": "image", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
        for key in cameras
    }
    features |= {
        "observation.state": {"dtype": "float32", "shape": (n,), "names": list(state_names)},
        "action": {"dtype": "float32", "shape": (n,), "names": list(state_names)},
        OBJECT_LABELS_KEY: {"dtype": "uint8", "shape": (h, w), "names": ["height", "width"]},
    }
    return features | {sensor.raw_key: sensor.raw_spec().feature() for sensor in sensors.values()}


def build_sensors(spec) -> dict:
    """The spec's sensors with their rigs (``sensor_params``)."""
    return {name: build_rig(name, spec.sensor_params.get(name, {})) for name in spec.sensors}


def generate(spec: SyntheticSpec, root: Path, repo_id: str) -> Path:
    """Write ``spec``'s episodes to ``root`` (must not exist) through LeRobotDataset's writer."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from omnivla.sim.tabletop import TabletopSim

    sensors = build_sensors(spec)
    sim = TabletopSim(sensors, image_size=spec.image_size, episode_length=spec.episode_length, fps=spec.fps)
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


def ensure_generated(
    name: str, tag: str, data_dir: str | Path, write: Callable[[Path, str], object]
) -> tuple[str, Path]:
    """(repo_id, root) of ``data_dir/<name>_<tag>``, written once by ``write(tmp_root, repo_id)``.

    One writer at a time (DDP ranks and parallel jobs all start here; the others wait, then reuse it); the
    dataset is written aside and renamed when complete, so an interrupted run leaves nothing a reader uses.
    """
    repo_id = f"omnivla/{name}_{tag}"
    root = Path(data_dir).expanduser().resolve() / f"{name}_{tag}"
    if (root / "meta" / "info.json").exists():
        return repo_id, root
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.with_name(root.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / "meta" / "info.json").exists():
            log.info("generating %s into %s", name, root)
            write_aside(root, lambda tmp: write(tmp, repo_id))
    return repo_id, root


def write_aside(root: Path, write: Callable[[Path], object]) -> Path:
    """``write(<root>.partial)``, then rename it to ``root``: readers never see a half-written dataset, and
    a leftover from an interrupted run is cleared first."""
    tmp = root.with_name(root.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    write(tmp)
    tmp.rename(root)
    return root
