"""Train an OmniVLA policy: `python train.py sensor=mmwave backbone=pi0` (see conf/ and README)."""

from __future__ import annotations

import os

os.environ.setdefault("WANDB_SILENT", "true")

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

import omnivla  # noqa: E402, F401  (registers the resolvers the configs use)


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    # imported here, not above: `--help`, `--cfg job` and a bad override answer without importing torch
    from omnivla.training.entry import run

    return run(cfg)


if __name__ == "__main__":
    main()
