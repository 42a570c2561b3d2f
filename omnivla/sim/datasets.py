"""Simulated episodes as LeRobotDatasets, written once: the helpers both simulators' recorders share (the
tabletop's ``omnivla.data.synthetic``, MuJoCo's ``omnivla.sim.record``).

A dataset folder's name carries a hash of its generation spec, its sensor rigs and the version of the code
that simulates it, so a changed setting never reuses a stale dataset; it is written aside and renamed when
complete, so an interrupted generation leaves nothing a later run would read.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from omnivla.files import exclusive, write_aside
from omnivla.perception.segmenter import OBJECT_LABELS_KEY
from omnivla.sensors.rig import build_rig, code_version

log = logging.getLogger(__name__)

RGB_KEY = "observation.images.top"
STATE_NAMES = ["x", "y", "z", "gripper"]


def spec_fingerprint(spec) -> str:
    """Short hash of every field of a generation spec (a dataclass) and of the version of the code that
    simulates it (sensor plugins and simulator): the dataset folder's name tag. Fields left at None are
    not hashed, so a field added with a None default changes no existing spec's hash."""
    plugins = [str(spec.sensor_params.get(n, {}).get("plugin", n)) for n in spec.sensors]
    code = code_version(plugins, spec.simulator_modules)
    fields = {key: value for key, value in asdict(spec).items() if value is not None}
    blob = json.dumps({**fields, "code": code}, sort_keys=True, default=list)
    return hashlib.sha1(blob.encode()).hexdigest()[:10]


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
    with exclusive(root):
        if not (root / "meta" / "info.json").exists():
            log.info("generating %s into %s", name, root)
            write_aside(root, lambda tmp: write(tmp, repo_id))
    return repo_id, root
