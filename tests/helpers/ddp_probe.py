"""DDP probe for tests/test_cli.py: ``python -m tests.helpers.ddp_probe OUT overrides...`` trains the real
module on two CPU ranks (Lightning re-runs this command for rank 1); each rank writes its final weights and
the frame indices it trained on, so the test can check that the ranks saw different data yet end equal."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import lightning as L
import torch

from omnivla.training.train import build, trainer_kwargs
from tests.conftest import compose_config


class DumpRank(L.Callback):
    def __init__(self, out: Path) -> None:
        self.out = out
        self.seen: list[int] = []

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        self.seen += [int(i) for i in batch["index"].flatten()]

    def on_train_end(self, trainer, module) -> None:
        rank = trainer.global_rank
        torch.save(module.policy.state_dict(), self.out / f"rank{rank}.pt")
        (self.out / f"rank{rank}.json").write_text(json.dumps(self.seen))


def main() -> None:
    out = Path(sys.argv[1])
    cfg = compose_config([*sys.argv[2:], "trainer=ddp_cpu"], out)
    L.seed_everything(cfg.seed)
    module, datamodule = build(cfg)
    trainer = L.Trainer(
        **trainer_kwargs(cfg.trainer),
        max_steps=cfg.train.max_steps,
        callbacks=[DumpRank(out)],
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
    )
    trainer.fit(module, datamodule=datamodule)


if __name__ == "__main__":
    main()
