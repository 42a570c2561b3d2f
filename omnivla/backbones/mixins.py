"""What the SmolVLA and Pi0 wrappers share: per-sensor projectors (model), checks and loading (policy).

The lerobot model classes (``VLAFlowMatching``, ``PI0Pytorch``) embed every image with one projector; the
:class:`SensorProjectorModel` mixin routes each image key to its own projector and puts the image tokens in
front of the language/state tokens that lerobot's own ``embed_prefix`` produces.
"""

from __future__ import annotations

import logging

import torch
from safetensors.torch import load_model
from torch import nn

from omnivla.backbones.base import copy_missing_projectors, make_sensor_projectors, projector_name

log = logging.getLogger(__name__)

PROJECTOR_PREFIX = "model.sensor_projectors."


class SensorProjectorModel:
    """Mixin for a lerobot core model; subclasses define ``rgb_projector`` and call ``init_projectors``."""

    image_keys: list[str]
    sensor_projectors: nn.ModuleDict

    @property
    def rgb_projector(self) -> nn.Module:
        raise NotImplementedError

    def init_projectors(self, config) -> None:
        self.image_keys = list(config.image_features)
        self.sensor_projectors = make_sensor_projectors(self.rgb_projector, config.sensor_image_keys)

    def projector_for(self, image_key: str) -> nn.Module:
        name = projector_name(image_key)
        # nn.ModuleDict has no .get()
        return self.sensor_projectors[name] if name in self.sensor_projectors else self.rgb_projector  # noqa: SIM401

    @staticmethod
    def prepend_image_tokens(
        embs: list[torch.Tensor], pad_masks: list[torch.Tensor], rest: tuple[torch.Tensor, ...]
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Image tokens (bidirectional attention, att mask 0) before lerobot's language/state prefix."""
        rest_embs, rest_pad, rest_att = rest
        n_img = sum(e.shape[1] for e in embs)
        img_att = torch.zeros(rest_att.shape[0], n_img, dtype=rest_att.dtype, device=rest_att.device)
        return (
            torch.cat([*embs, rest_embs], dim=1),
            torch.cat([*pad_masks, rest_pad], dim=1),
            torch.cat([img_att, rest_att], dim=1),
        )


class SensorProjectorPolicy:
    """Mixin for a lerobot ``PreTrainedPolicy``: image checks and projector-aware weight loading."""

    def check_images(self, batch: dict) -> None:
        missing = [k for k in self.config.image_features if k not in batch]
        if missing:
            raise KeyError(
                f"observation lacks image(s) {missing}; the policy expects {list(self.config.image_features)}"
            )

    def adopt_loaded_weights(
        self, missing: list[str], unexpected: list[str], source: str, strict: bool
    ) -> None:
        """After a ``strict=False`` load: copy the sensor projectors the checkpoint lacked, check the rest.

        Sensor projectors a (pretrained RGB-only) checkpoint lacks are copied from the loaded RGB projector;
        an OmniVLA checkpoint has them, so its trained sensor projectors are restored, never re-copied. Any
        other missing or unexpected tensor raises (``strict``) or is logged.
        """
        copied = copy_missing_projectors(
            self.model.sensor_projectors, self.model.rgb_projector, missing, PROJECTOR_PREFIX
        )
        adopted = tuple(f"{PROJECTOR_PREFIX}{name}." for name in copied)
        missing = [k for k in missing if not k.startswith(adopted)]
        if missing or unexpected:
            message = (
                f"{source} does not fit {type(self).__name__}: {len(missing)} missing keys {missing[:8]}, "
                f"{len(unexpected)} unexpected keys {list(unexpected)[:8]}"
            )
            if strict:
                message += (
                    " (backbone.strict_load=false loads it anyway, leaving the missing tensors initialised)"
                )
            if strict:
                raise RuntimeError(message)
            log.warning("checkpoint mismatch (strict=False): %s", message)
        self.projectors_copied_from_rgb = copied

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, strict: bool = True, **kwargs):
        """lerobot's ``from_pretrained``, strict by default, as Pi0's.

        lerobot's default (strict=False) loads a checkpoint that does not fit without a word, leaving the
        tensors it lacks random.
        """
        return super().from_pretrained(pretrained_name_or_path, strict=strict, **kwargs)

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """lerobot's loading step (``from_pretrained``), through :meth:`adopt_loaded_weights`."""
        from lerobot.utils.device_utils import resolve_safetensors_device

        missing, unexpected = load_model(
            model, model_file, strict=False, device=resolve_safetensors_device(map_location)
        )
        model.adopt_loaded_weights(missing, unexpected, model_file, strict)
        return model
