"""Record demonstrations into a LeRobotDataset: `python record.py` (the MuJoCo SO-101 with its scripted
expert), or `python record.py robot=so101 teleop=so101_leader drivers=paper_rig ...` on the real arm."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="record")
def main(cfg: DictConfig) -> None:
    from omnivla.hardware.commands import record_command

    record_command(cfg)


if __name__ == "__main__":
    main()
