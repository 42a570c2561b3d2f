"""Where the command-line tools start: ``train.py``'s config for their overrides, the sensor pipeline it
describes and the dataset it reads, so ``preview``, ``view``, ``precompute`` and ``lerobot_view`` see exactly
what training would."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omnivla.data.sources import DatasetSource, resolve_source
from omnivla.perception.pipeline import SensorPipeline

CONF = Path(__file__).resolve().parents[2] / "conf"


def compose_train_config(overrides: Sequence[str]):
    """conf/train.yaml with these overrides: the same groups and options as ``python train.py``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=list(overrides))


def compose_run_config(overrides: Sequence[str], run_dir: str | Path):
    """As :func:`compose_train_config`, with Hydra's runtime fields set as for a run in ``run_dir``, so code
    that reads them (``training.train``, ``HydraConfig.get()``) runs outside ``train.py`` (benchmarks)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict, read_write

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=list(overrides), return_hydra_config=True)
    with read_write(cfg), open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(run_dir)
    HydraConfig.instance().set_config(cfg)
    return cfg


@dataclass(frozen=True)
class Configured:
    cfg: Any
    pipeline: SensorPipeline
    source: DatasetSource

    def dataset(self):
        """The source as a LeRobotDataset (generated first if it is the embedded simulated data)."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        source = self.source
        return LeRobotDataset(source.repo_id, root=source.root, revision=source.revision)


def configured(overrides: Sequence[str], preflight: bool = False) -> Configured:
    """The config, pipeline and data source of ``train.py <overrides>``; ``preflight``: an unreachable
    segmentation model fails now."""
    cfg = compose_train_config(overrides)
    pipeline = SensorPipeline.from_config(
        cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, rgb_key=cfg.data.rgb_key
    )
    if preflight:
        pipeline.segmenter.preflight()
    return Configured(cfg, pipeline, resolve_source(cfg.data, cfg.sensor))
