"""LightningModule around a lerobot policy and its pre/post-processors."""

from __future__ import annotations

from typing import Any

import lightning as L
import torch
from lerobot.utils.constants import OBS_STATE

from omnivla.data.augment import PlanarShift


def drop_state(batch: dict[str, Any], p: float, dims: tuple[int, ...] | None = None) -> dict[str, Any]:
    """Replace the normalised state (its ``dims``; None: all) of a random ``p`` of the samples by 0 (the
    dataset mean).

    Behaviour cloning with proprioception learns to continue the motion the state already shows and to
    ignore the cameras (the copycat problem); where the state is hidden, only the images tell where to go,
    so the image path is trained on every frame, not only on the few where the state says nothing (the
    episode's start). Hiding only where the arm is (x, y) keeps what the images barely show (the height and
    the jaw opening: grasped or not). The policy still reads the whole state at inference.
    """
    state = batch[OBS_STATE]
    hide = torch.rand(state.shape[0], device=state.device) < p
    mask = torch.zeros(state.shape[-1], dtype=torch.bool, device=state.device)
    mask[list(dims) if dims is not None else slice(None)] = True
    hidden = hide.view(-1, *([1] * (state.dim() - 1))) & mask
    return {**batch, OBS_STATE: state.masked_fill(hidden, 0.0)}


class OmniVLAModule(L.LightningModule):
    """Trains a lerobot policy with its own optimizer and scheduler presets (AdamW + cosine warmup).

    The lerobot preprocessor (normalisation, tokenisation, device) runs inside the step, so the Lightning
    checkpoint and the exported lerobot folder describe the same model.
    """

    def __init__(
        self,
        policy,
        preprocessor,
        postprocessor,
        max_steps: int,
        state_dropout: float = 0.0,
        augment: PlanarShift | None = None,
        state_dropout_dims: tuple[int, ...] | None = None,
    ) -> None:
        super().__init__()
        if not 0.0 <= state_dropout < 1.0:
            raise ValueError(f"train.state_dropout must be in [0, 1), got {state_dropout}")
        self.policy = policy
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        self.max_steps = max_steps
        self.state_dropout = float(state_dropout)
        self.state_dropout_dims = state_dropout_dims
        self.augment = augment

    def _loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, Any]]:
        if self.training and self.augment is not None:
            batch = self.augment(batch)
        batch = self.preprocessor(batch)
        if self.training and self.state_dropout > 0:
            batch = drop_state(batch, self.state_dropout, self.state_dropout_dims)
        loss, info = self.policy.forward(batch)
        return loss, info or {}

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        loss, info = self._loss(batch)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite training loss {loss.item()} at step {self.global_step}")
        bs = batch["action"].shape[0]
        self.log("train/loss", loss, prog_bar=True, batch_size=bs, sync_dist=False)
        if self._logs_this_step():
            for key, value in info.items():
                if key != "loss" and isinstance(value, int | float):
                    self.log(f"train/{key}", float(value), batch_size=bs)
        return loss

    def _logs_this_step(self) -> bool:
        """Whether the trainer writes this step's logs (every ``log_every_n_steps``): the per-step extras
        and the gradient norm are computed only then, since on a small CPU run they cost ~10% of a step."""
        trainer = self._trainer
        if trainer is None or not trainer.log_every_n_steps:
            return trainer is None
        return (self.global_step + 1) % trainer.log_every_n_steps == 0

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        loss, _ = self._loss(batch)
        self.log("val/loss", loss, prog_bar=True, batch_size=batch["action"].shape[0], sync_dist=True)
        return loss

    def on_before_optimizer_step(self, optimizer) -> None:
        if not self._logs_this_step():
            return
        norms = [p.grad.detach().norm() for p in self.policy.parameters() if p.grad is not None]
        if norms:
            self.log("train/grad_norm", torch.stack(norms).norm(), batch_size=1)

    def configure_optimizers(self):
        config = self.policy.config
        params = [p for p in self.policy.parameters() if p.requires_grad]
        optimizer = config.get_optimizer_preset().build(params)
        scheduler_cfg = config.get_scheduler_preset()
        if scheduler_cfg is None:
            return optimizer
        scheduler = scheduler_cfg.build(optimizer, self.max_steps)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
