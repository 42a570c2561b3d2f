"""OmniVLA-SmolVLA policy: lerobot's SmolVLA with one projector per sensor image.

The sensor-masked images go through SmolVLM's frozen vision encoder like any camera, then through their own
copy of the RGB connector (``model.vlm_with_expert.vlm.model.connector``). Everything else is lerobot's
SmolVLA, so checkpoints are lerobot-format and the action expert is untouched.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.common.flow_matching import sample_time_beta
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy, VLAFlowMatching, make_att_2d_masks

from omnivla.backbones.mixins import SensorProjectorModel, SensorProjectorPolicy
from omnivla.backbones.tiny_assets import TinyVLMSpec, write_tiny_smolvlm
from omnivla.backbones.tiny_init import init_position_embedding
from omnivla_plugins.backbones.smolvla import POLICY_TYPE
from omnivla_plugins.backbones.smolvla.configuration_omnivla_smolvla import OmniVLASmolVLAConfig


class OmniVLAFlowMatching(SensorProjectorModel, VLAFlowMatching):
    """VLAFlowMatching whose image tokens come from a per-image-key projector."""

    def __init__(self, config: OmniVLASmolVLAConfig, rtc_processor=None) -> None:
        super().__init__(config, rtc_processor=rtc_processor)
        self.init_projectors(config)

    @property
    def rgb_projector(self) -> torch.nn.Module:
        return self.vlm_with_expert.get_vlm_model().connector

    def sample_time(self, bsize, device):
        """lerobot's time sampling, with the Beta's parameters from the config (Pi0's fields)."""
        alpha, beta = self.config.time_sampling_beta_alpha, self.config.time_sampling_beta_beta
        return sample_time_beta(bsize, device, alpha=alpha, beta=beta, scale=0.999, offset=0.001)

    def forward(self, images, img_masks, lang_tokens, lang_masks, state, actions, noise=None, time=None):
        """lerobot's training loss; with ``noise_samples_per_observation`` k > 1, the prefix goes through the
        VLM once, as at inference, and k noisy copies of each chunk (``noise`` and ``time``, when given, one
        per copy: batch x k) are denoised from its cache. Returns each sample's loss averaged over its
        copies, shaped as lerobot's (batch, chunk, action dims), so padding masks apply unchanged."""
        copies = self.config.noise_samples_per_observation
        if copies == 1:
            return super().forward(images, img_masks, lang_tokens, lang_masks, state, actions, noise, time)
        bsize = actions.shape[0]
        actions = actions.repeat_interleave(copies, dim=0)
        noise = self.sample_noise(actions.shape, actions.device) if noise is None else noise
        time = self.sample_time(actions.shape[0], actions.device) if time is None else time
        t = time[:, None, None]
        x_t = t * noise + (1 - t) * actions
        prefix_embs, prefix_pad_masks, prefix_att_masks = self.embed_prefix(
            images, img_masks, lang_tokens, lang_masks, state=state
        )
        _, past_key_values = self.vlm_with_expert.forward(
            attention_mask=make_att_2d_masks(prefix_pad_masks, prefix_att_masks),
            position_ids=torch.cumsum(prefix_pad_masks, dim=1) - 1,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=True,
        )
        past_key_values.batch_repeat_interleave(copies)
        v_t = self.denoise_step(prefix_pad_masks.repeat_interleave(copies, dim=0), past_key_values, x_t, time)
        losses = F.mse_loss(noise - actions, v_t, reduction="none")
        return losses.view(bsize, copies, *losses.shape[1:]).mean(dim=1)

    def embed_image(self, image: torch.Tensor, image_key: str) -> torch.Tensor:
        return self.projector_for(image_key)(self._encode([image])[0])

    def embed_images(self, images: list[torch.Tensor]) -> list[torch.Tensor]:
        """Every camera's tokens, in ``image_keys`` order. The vision encoder is shared by all cameras, so
        same-sized images go through it as one batch: one pass instead of one per camera, which on a small
        CPU model (where a step costs its kernel launches, not its FLOPs) saves about a tenth of a step."""
        hiddens = self._encode(images)
        return [self.projector_for(key)(hidden) for key, hidden in zip(self.image_keys, hiddens, strict=True)]

    def _encode(self, images: list[torch.Tensor]) -> list[torch.Tensor]:
        vision = self.vlm_with_expert.get_vlm_model().vision_model

        def encode(pixels: torch.Tensor) -> torch.Tensor:
            return vision(
                pixel_values=pixels.to(dtype=vision.dtype), patch_attention_mask=None
            ).last_hidden_state

        if len(images) > 1 and len({tuple(image.shape[1:]) for image in images}) == 1:
            return list(encode(torch.cat(images)).split([image.shape[0] for image in images]))
        return [encode(image) for image in images]

    def _special_tokens(self, tokens: torch.Tensor, bsize: int) -> torch.Tensor:
        emb = self.vlm_with_expert.embed_language_tokens(tokens.to(device=self.vlm_with_expert.vlm.device))
        return emb.unsqueeze(0).expand(bsize, -1, -1)

    def embed_prefix(self, images, img_masks, lang_tokens, lang_masks, state=None):
        """Image tokens (in image_keys order) + lerobot's own language/state embedding."""
        embs, pad_masks = [], []
        tokens = self.embed_images(list(images)) if images else []
        for img, img_mask, image_tokens in zip(images, img_masks, tokens, strict=True):
            bsize = img.shape[0]
            parts = [image_tokens]
            parts[0] = parts[0] * torch.tensor(parts[0].shape[-1] ** 0.5, dtype=parts[0].dtype)
            if self.add_image_special_tokens:
                parts = [
                    self._special_tokens(self.global_image_start_token, bsize),
                    parts[0],
                    self._special_tokens(self.image_end_token, bsize),
                ]
            for part in parts:
                embs.append(part)
                pad_masks.append(img_mask[:, None].expand(bsize, part.shape[1]))
        rest = super().embed_prefix([], [], lang_tokens, lang_masks, state=state)
        return self.prepend_image_tokens(embs, pad_masks, rest)


def train_key_values_the_expert_reads(vlm_with_expert) -> None:
    """Make trainable the key/value projections (and their input norm) of each frozen VLM layer that an
    action-expert layer attends to. lerobot freezes the VLM's last layer whole because its
    output feeds nothing, but the expert's layer beside it still reads the prefix through those projections:
    frozen random ones (a tiny VLM's: 64 wide, 32 of keys) hand the expert a fixed random view of the image
    tokens. Only what gets a gradient is unfrozen, so DDP still finds no unused parameter."""
    text_model = vlm_with_expert.get_vlm_model().text_model
    layers = vlm_with_expert.get_model_layers([text_model, vlm_with_expert.lm_expert])
    for layer, expert_layer in zip(*layers, strict=True):
        if expert_layer is None or layer.self_attn.k_proj.weight.requires_grad:
            continue
        for module in (layer.input_layernorm, layer.self_attn.k_proj, layer.self_attn.v_proj):
            module.requires_grad_(True)


class OmniVLASmolVLAPolicy(SensorProjectorPolicy, SmolVLAPolicy):
    """lerobot SmolVLAPolicy with per-sensor projectors; loads and saves like any lerobot policy."""

    config_class = OmniVLASmolVLAConfig
    name = POLICY_TYPE
    parameter_groups = {
        "vision encoder": ("vision_model",),
        "sensor projectors": ("sensor_projectors",),
        "RGB projector": ("model.connector",),
        "language model": ("text_model", "lm_head"),
        "action expert": ("lm_expert", "action_", "state_proj"),
    }

    def __init__(self, config: OmniVLASmolVLAConfig, **kwargs) -> None:
        """SmolVLAPolicy.__init__'s steps with the OmniVLA model in place of lerobot's VLAFlowMatching, which
        the parent constructor would build first only to be thrown away (tests/test_lerobot_layout.py fails
        when lerobot adds a step)."""
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self.init_rtc_processor()
        self.model = OmniVLAFlowMatching(config, rtc_processor=self.rtc_processor)
        if config.tiny_vlm is not None:  # random weights: give the encoder a spatial code (tiny_init)
            vision = self.model.vlm_with_expert.get_vlm_model().vision_model
            init_position_embedding(vision.embeddings.position_embedding)
        if config.train_last_vlm_kv and not config.train_expert_only:
            train_key_values_the_expert_reads(self.model.vlm_with_expert)
        self.reset()

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config=None, **kwargs):
        """lerobot's loader; a tiny checkpoint's VLM folder (config and tokenizer, no weights: the weights are
        the checkpoint's) is first written where its config names it, e.g. on another machine, so that the
        constructor only constructs."""
        if config is None:  # as lerobot's loader: hub arguments and config overrides (e.g. device)
            overrides = {k: v for k, v in kwargs.items() if k != "strict"}
            config = PreTrainedConfig.from_pretrained(pretrained_name_or_path, **overrides)
        if getattr(config, "tiny_vlm", None) is not None:
            write_tiny_smolvlm(config.vlm_model_name, TinyVLMSpec(**config.tiny_vlm))
        return super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)

    @property
    def parameter_notes(self) -> list[str]:
        """What the parameter report's counts do not say by themselves."""
        if self.config.train_expert_only:
            return []
        frozen = sum(
            p.numel()
            for n, p in self.model.vlm_with_expert.vlm.named_parameters()
            if "text_model" in n and not p.requires_grad
        )
        key_values = (
            "its key/value projections train (train_last_vlm_kv)"
            if self.config.train_last_vlm_kv
            else "its key/value projections included"
        )
        return [
            f"language model: {frozen:,} parameters stay frozen with train_expert_only=false: lerobot's "
            f"SmolVLA freezes the VLM's last layer ({key_values}), final norm and lm_head (its DDP "
            "workaround); the paper trains the whole LLM"
        ]

    def prepare_images(self, batch):
        self.check_images(batch)
        return super().prepare_images(batch)
