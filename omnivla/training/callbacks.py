"""Callbacks: export a lerobot-format policy folder when training ends or is interrupted."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L

log = logging.getLogger(__name__)


def log_image(trainer: L.Trainer, key: str, path: Path, caption: str) -> None:
    """``path`` (a PNG) into every logger that takes images (wandb: a media panel beside the scalars)."""
    for logger in trainer.loggers:
        if hasattr(logger, "log_image"):
            logger.log_image(key=key, images=[str(path)], caption=[caption], step=trainer.global_step)


def export_policy(module, folder: Path, state_dict: dict | None = None) -> Path:
    """config.json + model.safetensors + pre/post-processor files (with normalisation stats).

    ``state_dict``: the policy's full weights when they are sharded (FSDP) and were gathered by the caller.
    LoRA adapters are merged into the weights, so the folder loads without peft.
    """
    from omnivla.backbones.lora import merged_state_dict

    folder.mkdir(parents=True, exist_ok=True)
    scaling = getattr(module.policy, "lora_scaling", None)  # set by BackbonePlugin.add_adapters
    if scaling is not None:
        state = module.policy.state_dict() if state_dict is None else state_dict
        state_dict = merged_state_dict(state, scaling)
    module.policy.save_pretrained(folder, state_dict=state_dict)
    module.preprocessor.save_pretrained(folder)
    module.postprocessor.save_pretrained(folder)
    return folder


class ExportPolicy(L.Callback):
    """Writes ``<dir>/policy`` (lerobot format) at the end of training and on interruption."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def _export(self, trainer: L.Trainer, module) -> None:
        state = None
        if trainer.world_size > 1:  # a collective: under FSDP every rank holds only a shard
            full = trainer.strategy.lightning_module_state_dict()
            state = {k.removeprefix("policy."): v for k, v in full.items() if k.startswith("policy.")}
        if trainer.is_global_zero:
            export_policy(module, self.folder, state_dict=state)
            log.info("lerobot policy saved to %s (step %d)", self.folder, trainer.global_step)

    def on_train_end(self, trainer, module) -> None:
        self._export(trainer, module)

    def on_exception(self, trainer, module, exception) -> None:
        # Ctrl-C in a single process; with several ranks a collective could hang: last.ckpt is there.
        if isinstance(exception, KeyboardInterrupt) and trainer.world_size == 1:
            self._export(trainer, module)


class PreviewImages(L.Callback):
    """``preview.png`` at the start of training: the RGB frame and every image the policy sees, per row."""

    def __init__(self, path: str | Path, rows: int = 4) -> None:
        self.path = Path(path)
        self.rows = rows

    def on_fit_start(self, trainer, module) -> None:
        if not trainer.is_global_zero:
            return
        from omnivla.perception.samples import to_uint8_hwc
        from omnivla.preview import contact_sheet, pick_frames, write_png

        dataset = trainer.datamodule.train_set
        keys = list(module.policy.config.image_features)
        rows = []
        for i in pick_frames(len(dataset), self.rows):
            sample = dataset[i]
            rows.append([to_uint8_hwc(sample[k]) for k in keys])
        titles = [k.rsplit(".", 1)[-1] for k in keys]
        write_png(self.path, contact_sheet(rows, titles))
        log_image(trainer, "preview", self.path, "what the policy sees: " + " | ".join(titles))


class PlotMetrics(L.Callback):
    """``loss.png`` (train/val loss per step) from the CSV log when training ends."""

    def __init__(self, csv_path: str | Path, path: str | Path) -> None:
        self.csv_path = Path(csv_path)
        self.path = Path(path)

    def on_train_end(self, trainer, module) -> None:
        if trainer.is_global_zero and self.csv_path.exists():
            from omnivla.plots import plot_metrics

            for logger in trainer.loggers:
                logger.save()
            plot_metrics(self.csv_path, self.path)
            if self.path.exists():
                log_image(trainer, "loss", self.path, "train/val loss per step")
