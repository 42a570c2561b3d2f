"""Callbacks: export a lerobot-format policy folder when training ends or is interrupted."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L

log = logging.getLogger(__name__)


def export_policy(module, folder: Path) -> Path:
    """config.json + model.safetensors + pre/post-processor files (with normalisation stats)."""
    folder.mkdir(parents=True, exist_ok=True)
    module.policy.save_pretrained(folder)
    module.preprocessor.save_pretrained(folder)
    module.postprocessor.save_pretrained(folder)
    return folder


class ExportPolicy(L.Callback):
    """Writes ``<dir>/policy`` (lerobot format) at the end of training and on interruption."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def _export(self, trainer: L.Trainer, module) -> None:
        if trainer.is_global_zero:
            export_policy(module, self.folder)
            log.info("lerobot policy saved to %s (step %d)", self.folder, trainer.global_step)

    def on_train_end(self, trainer, module) -> None:
        self._export(trainer, module)

    def on_exception(self, trainer, module, exception) -> None:
        if isinstance(exception, KeyboardInterrupt):
            self._export(trainer, module)
