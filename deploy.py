"""Run a trained policy on a robot in real time: `python deploy.py checkpoint=<run>/policy` (the MuJoCo
SO-101), or `python deploy.py checkpoint=<run>/policy robot=so101 drivers=paper_rig task="..."`."""

from __future__ import annotations

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="deploy")
def main(cfg: DictConfig) -> None:
    from omnivla.hardware.commands import deploy_command

    deploy_command(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
