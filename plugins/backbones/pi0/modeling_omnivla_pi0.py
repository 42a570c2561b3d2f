"""OmniVLA-Pi0 policy: lerobot's Pi0 with one PaliGemma ``multi_modal_projector`` copy per sensor image.

The tiny offline architecture is built by subclassing lerobot's classes with small Gemma/SigLIP sizes;
lerobot's module globals are never touched. With ``pretrained`` set, real weights (``lerobot/pi0_base``) load.
"""

from __future__ import annotations

from typing import Literal

import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.pi0.modeling_pi0 import PaliGemmaWithExpertModel, PI0Policy, PI0Pytorch
from lerobot.policies.pi_gemma import PaliGemmaForConditionalGenerationWithPiGemma, PiGemmaForCausalLM
from lerobot.policies.pretrained import PreTrainedPolicy
from safetensors.torch import load_file
from torch import nn
from transformers import CONFIG_MAPPING
from transformers.utils import cached_file

from omnivla.backbones.mixins import SensorProjectorModel, SensorProjectorPolicy
from omnivla.backbones.tiny_init import init_position_embedding
from omnivla_plugins.backbones.pi0 import POLICY_TYPE, TinyPi0Spec
from omnivla_plugins.backbones.pi0.configuration_omnivla_pi0 import OmniVLAPi0Config


class TinyPaliGemmaWithExpert(PaliGemmaWithExpertModel):
    """PaliGemmaWithExpertModel with every size taken from a TinyPi0Spec."""

    def __init__(
        self,
        spec: TinyPi0Spec,
        precision: Literal["bfloat16", "float32"] = "float32",
        freeze_vision_encoder: bool = False,
        train_expert_only: bool = False,
    ) -> None:
        nn.Module.__init__(self)
        self.freeze_vision_encoder = freeze_vision_encoder
        self.train_expert_only = train_expert_only
        vlm = CONFIG_MAPPING["paligemma"](
            text_config={
                "model_type": "gemma",
                "hidden_size": spec.width,
                "intermediate_size": 2 * spec.width,
                "num_attention_heads": spec.num_heads,
                "num_key_value_heads": spec.kv_heads,
                "head_dim": spec.head_dim,
                "num_hidden_layers": spec.depth,
                "vocab_size": spec.vocab_size,
                "hidden_activation": "gelu_pytorch_tanh",
            },
            vision_config={
                "model_type": "siglip_vision_model",
                "hidden_size": spec.vision_hidden,
                "intermediate_size": 2 * spec.vision_hidden,
                "num_hidden_layers": spec.vision_layers,
                "num_attention_heads": spec.vision_heads,
                "image_size": spec.image_size,
                "patch_size": spec.patch_size,
                "projection_dim": spec.width,
                "projector_hidden_act": "gelu_fast",
            },
            projection_dim=spec.width,
            image_token_index=spec.vocab_size - 1,
        )
        vlm.text_config.use_adarms = False
        vlm.text_config.adarms_cond_dim = None
        expert = CONFIG_MAPPING["gemma"](
            head_dim=spec.head_dim,
            hidden_size=spec.expert_width,
            intermediate_size=2 * spec.expert_width,
            num_attention_heads=spec.num_heads,
            num_hidden_layers=spec.depth,
            num_key_value_heads=spec.kv_heads,
            vocab_size=spec.vocab_size,
            hidden_activation="gelu_pytorch_tanh",
            use_adarms=False,
            adarms_cond_dim=None,
        )
        self.paligemma = PaliGemmaForConditionalGenerationWithPiGemma(config=vlm)
        self.gemma_expert = PiGemmaForCausalLM(config=expert)
        self.gemma_expert.model.embed_tokens = None
        self.to_bfloat16_for_selected_params(precision)
        self._set_requires_grad()


class OmniVLAPi0Model(SensorProjectorModel, PI0Pytorch):
    """PI0Pytorch with per-image-key projectors and, optionally, a tiny architecture."""

    def __init__(self, config: OmniVLAPi0Config, rtc_processor=None) -> None:
        if config.tiny_gemma is None:
            super().__init__(config, rtc_processor=rtc_processor)
        else:
            self._init_tiny(config, rtc_processor, TinyPi0Spec(**config.tiny_gemma))
        self.init_projectors(config)
        self.freeze_unused_parameters()

    def freeze_unused_parameters(self) -> None:
        """Freeze what never receives a gradient: both lm_heads, the VLM's final norm, the parts of its
        last layer after attention (the expert reads only that layer's keys/values) and the vision tower's
        pooling head (the patch tokens are the image tokens).

        Training is unchanged (they had no gradient); DDP without find_unused_parameters then works, and
        the trainable-parameter count is honest. SmolVLA's wrapper in lerobot does the same.
        """
        paligemma = self.paligemma_with_expert.paligemma
        last = f"model.language_model.layers.{len(paligemma.model.language_model.layers) - 1}."
        unused = ("lm_head.", "model.language_model.norm.", f"{last}self_attn.o_proj.", f"{last}mlp.")
        for name, param in paligemma.named_parameters():
            if name.startswith(unused) or name.startswith(f"{last}post_attention_layernorm."):
                param.requires_grad = False
        for param in self.paligemma_with_expert.gemma_expert.lm_head.parameters():
            param.requires_grad = False
        vision = paligemma.model.vision_tower.vision_model
        if getattr(vision, "head", None) is not None:  # SigLIP's pooling head: Pi0 reads the patch tokens
            for param in vision.head.parameters():
                param.requires_grad = False

    def _init_tiny(self, config: OmniVLAPi0Config, rtc_processor, spec: TinyPi0Spec) -> None:
        # Mirrors PI0Pytorch.__init__, with the tiny PaliGemma in place of the gemma_2b/300m variants.
        nn.Module.__init__(self)
        self.config = config
        self.rtc_processor = rtc_processor
        self.paligemma_with_expert = TinyPaliGemmaWithExpert(
            spec,
            precision=config.dtype,
            freeze_vision_encoder=config.freeze_vision_encoder,
            train_expert_only=config.train_expert_only,
        )
        width = spec.expert_width
        self.action_in_proj = nn.Linear(config.max_action_dim, width)
        self.action_out_proj = nn.Linear(width, config.max_action_dim)
        self.state_proj = nn.Linear(config.max_state_dim, width)
        self.action_time_mlp_in = nn.Linear(2 * width, width)
        self.action_time_mlp_out = nn.Linear(width, width)
        self.gradient_checkpointing_enabled = False
        if config.compile_model:  # as PI0Pytorch.__init__ does for the full-size model
            self.sample_actions = torch.compile(self.sample_actions, mode=config.compile_mode)
            self.forward = torch.compile(self.forward, mode=config.compile_mode)

    @property
    def rgb_projector(self) -> nn.Module:
        return self.paligemma_with_expert.paligemma.model.multi_modal_projector

    def embed_image(self, image: torch.Tensor, image_key: str) -> torch.Tensor:
        """As PaliGemmaWithExpertModel.embed_image (float32 vision path), with the key's projector."""
        out_dtype = image.dtype
        tower = self.paligemma_with_expert.paligemma.model.vision_tower
        hidden = tower(image.to(torch.float32)).last_hidden_state
        return self.projector_for(image_key)(hidden).to(out_dtype)

    def embed_prefix(self, images, img_masks, lang_tokens, lang_masks):
        embs, pad_masks = [], []
        for key, img, img_mask in zip(self.image_keys, images, img_masks, strict=True):
            emb = self._apply_checkpoint(self.embed_image, img, key)
            embs.append(emb)
            pad_masks.append(img_mask[:, None].expand(emb.shape[0], emb.shape[1]))
        return self.prepend_image_tokens(
            embs, pad_masks, super().embed_prefix([], [], lang_tokens, lang_masks)
        )


def masked_flow_loss(
    losses: torch.Tensor, pad: torch.Tensor, reduction: str = "mean"
) -> tuple[torch.Tensor, dict]:
    """The flow-matching loss over real steps only: ``losses`` (batch, steps, dims), ``pad`` (batch, steps).

    ``mean``: the mean over every real (step, dim) of the batch; ``none``: one mean per sample over its own
    real steps. A sample with no real step counts as one element of zero loss (never a division by 0).
    """
    valid = (~pad).unsqueeze(-1).to(losses.dtype)
    kept = losses * valid
    count = (valid.sum(dim=(1, 2)) * losses.shape[-1]).clamp_min(1)
    per_sample = kept.sum(dim=(1, 2)) / count
    info = {"loss_per_dim": (kept.sum(dim=(0, 1)) / valid.sum().clamp_min(1)).tolist()}
    if reduction == "none":
        info["loss"] = per_sample.mean().item()
        return per_sample, info
    loss = kept.sum() / count.sum()
    info["loss"] = loss.item()
    return loss, info


class OmniVLAPi0Policy(SensorProjectorPolicy, PI0Policy):
    """lerobot PI0Policy with per-sensor projectors."""

    config_class = OmniVLAPi0Config
    name = POLICY_TYPE
    parameter_groups = {
        "vision encoder": ("vision_tower",),
        "sensor projectors": ("sensor_projectors",),
        "RGB projector": ("multi_modal_projector",),
        "language model": ("language_model", "lm_head"),
        "action expert": ("gemma_expert", "action_", "state_proj"),
    }

    def __init__(self, config: OmniVLAPi0Config, **kwargs) -> None:
        """PI0Policy.__init__'s steps with the OmniVLA model in place of lerobot's PI0Pytorch (full PaliGemma
        size), which the parent constructor would build first only to be thrown away
        (tests/test_lerobot_layout.py fails when lerobot adds a step)."""
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self.init_rtc_processor()
        self.model = OmniVLAPi0Model(config, rtc_processor=self.rtc_processor)
        if config.tiny_gemma is not None:  # random weights: give the encoder a spatial code (tiny_init)
            tower = self.model.paligemma_with_expert.paligemma.model.vision_tower
            init_position_embedding(tower.vision_model.embeddings.position_embedding)
        if config.gradient_checkpointing:
            self.model.gradient_checkpointing_enable()
        self.model.to(config.device)
        self.reset()

    def _preprocess_images(self, batch):
        self.check_images(batch)
        return super()._preprocess_images(batch)

    def forward(self, batch: dict[str, torch.Tensor], reduction: str = "mean"):
        """PI0Policy.forward, with steps past the episode end (``action_is_pad``) left out of the loss.

        Padded steps are also set to the last real action before noising (lerobot already repeats it
        there), so whatever a dataset stores past the end changes neither the inputs nor the loss.
        """
        if not self.config.mask_padded_actions or "action_is_pad" not in batch:
            return super().forward(batch, reduction=reduction)
        images, img_masks = self._preprocess_images(batch)
        lang = (batch["observation.language.tokens"], batch["observation.language.attention_mask"])
        pad = batch["action_is_pad"]
        steps = torch.arange(pad.shape[1], device=pad.device).expand_as(pad)
        last_real = torch.cummax(torch.where(pad, torch.zeros_like(steps), steps), dim=1).values
        actions = self.prepare_action(batch)
        actions = actions.gather(1, last_real[..., None].expand_as(actions))
        state = self.prepare_state(batch)
        noise = self.model.sample_noise(actions.shape, actions.device)  # same RNG order as lerobot's
        time = self.model.sample_time(actions.shape[0], actions.device)
        losses = self.model.forward(images, img_masks, *lang, state, actions, noise, time)
        losses = losses[:, :, : self.config.output_features["action"].shape[0]]
        return masked_flow_loss(losses, pad, reduction)

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config=None, strict: bool = True, **kwargs):
        """Load lerobot Pi0 weights (e.g. pi0_base) or an OmniVLA-Pi0 checkpoint, loudly.

        lerobot's PI0Policy.from_pretrained loads with strict=True and, on any error (such as the sensor
        projectors a pi0_base checkpoint lacks), prints a warning and returns the randomly initialised
        model. Here the weights go through ``adopt_loaded_weights`` (shared with SmolVLA): missing sensor
        projectors are copied from the loaded RGB projector, and any other mismatch raises.
        """
        path = str(pretrained_name_or_path)
        if config is None:
            config = PreTrainedConfig.from_pretrained(path, **kwargs)
        policy = cls(config)
        state = policy._fix_pytorch_state_dict_keys(load_file(cached_file(path, "model.safetensors")), config)
        state = {k if k.startswith("model.") else f"model.{k}": v for k, v in state.items()}
        policy.adopt_loaded_weights(*policy.load_state_dict(state, strict=False), path, strict)
        policy.to(config.device)
        policy.eval()
        return policy
