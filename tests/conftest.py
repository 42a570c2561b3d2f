"""Shared fixtures: offline environment, Hydra compose helper, a tiny synthetic dataset."""

from __future__ import annotations

import os

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["WANDB_MODE"] = "offline"
os.environ["WANDB_SILENT"] = "true"
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest-xdist runs two workers on the two cores: one thread each, in-process and in the commands the
    # tests start (OpenMP threads that outnumber the cores spin-wait and make training many times slower)
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)  # in case a pytest plugin imported torch before OMP_NUM_THREADS was set

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402
from hydra.core.global_hydra import GlobalHydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, open_dict, read_write  # noqa: E402

import omnivla  # noqa: E402, F401  (registers the resolvers the configs use)

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
# Small enough for seconds, big enough for a train/val split by episode.
TINY_DATA = ["data.episodes_per_task=2", "data.episode_length=12"]
#: the files that take longest (about 250 s, then 60 s down to 20 s in a CI run), run first in this order: the
#: two xdist workers take whole files (``--dist loadfile --no-loadscope-reorder``) in collection order, so the
#: short files fill in at the end instead of one long file running alone
LONG_FILES_FIRST = (
    "tests/test_learning.py",
    "tests/test_docs.py",
    "tests/test_cli.py",
    "tests/test_cluster.py",
    "tests/test_bench_learning.py",
    "tests/hardware/test_record.py",
    "tests/test_train.py",
    "tests/test_faults.py",
    "tests/sim/test_gym_env.py",
    "tests/test_backbones.py",
)


def compose_config(overrides: list[str], out_dir: Path | None = None) -> DictConfig:
    """The config `python train.py <overrides>` would get, with Hydra's runtime fields set.

    Tests run on ``preset=smoke`` (the smallest backbone, a short schedule) unless they name a preset.
    """
    if not any(o.split("=", 1)[0].lstrip("+~") == "preset" for o in overrides):
        overrides = ["preset=smoke", *overrides]
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=overrides, return_hydra_config=True)
    if out_dir is not None:
        with read_write(cfg), open_dict(cfg):
            cfg.hydra.runtime.output_dir = str(out_dir)
    HydraConfig.instance().set_config(cfg)
    return cfg


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """One data folder for the whole session: synthetic dataset and tiny model assets are made once."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session")
def tiny_overrides(data_dir) -> list[str]:
    return ["preset=smoke", f"data.dir={data_dir}", *TINY_DATA, "train.batch_size=2", "logger=csv"]


def pytest_collection_modifyitems(session, config, items) -> None:
    """Longest files first (``LONG_FILES_FIRST``), the rest in their usual order: the suite's wall time is
    then about half its total instead of ending on one long file."""
    missing = [name for name in LONG_FILES_FIRST if not (ROOT / name).is_file()]
    if missing:
        raise pytest.UsageError(f"tests/conftest.py LONG_FILES_FIRST: no such files {missing}")
    rank = {name: i for i, name in enumerate(LONG_FILES_FIRST)}

    def place(item) -> int:
        return rank.get(item.path.resolve().relative_to(ROOT).as_posix(), len(rank))

    items.sort(key=place)  # stable: each file keeps its own order
