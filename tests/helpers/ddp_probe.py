"""A Lightning callback for tests/test_cli.py's DDP test (``+callbacks.dump_rank={_target_:
tests.helpers.ddp_probe.DumpRank, out: DIR}``): each rank writes its final weights and the frame indices it
trained on, so the test can check that the ranks saw different data yet end equal."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import torch


class DumpRank(L.Callback):
    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.seen: list[int] = []

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        self.seen += [int(i) for i in batch["index"].flatten()]

    def on_train_end(self, trainer, module) -> None:
        rank = trainer.global_rank
        torch.save(module.policy.state_dict(), self.out / f"rank{rank}.pt")
        (self.out / f"rank{rank}.json").write_text(json.dumps(self.seen))
