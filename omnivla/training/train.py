"""``train(cfg)``: compose sensors, segmenter, backbone, data and trainer from a Hydra config and fit."""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import OBS_STATE
from omegaconf import DictConfig, OmegaConf

from omnivla.backbones.base import format_parameter_report, parameter_report
from omnivla.data.augment import PlanarShift
from omnivla.data.datamodule import OmniVLADataModule, check_start_frames
from omnivla.data.sources import resolve_source
from omnivla.paths import optional_user_path, user_path
from omnivla.perception.pipeline import SensorPipeline
from omnivla.registry import BACKBONES, build_plugin
from omnivla.training.module import OmniVLAModule

log = logging.getLogger(__name__)


def policy_features(meta, pipeline: SensorPipeline) -> tuple[dict, dict]:
    """Policy inputs in token order: sensor images, RGB camera(s), state; output: action."""
    cameras = [k for k, ft in meta.features.items() if ft["dtype"] in ("image", "video")]
    h, w, c = meta.features[pipeline.rgb_key]["shape"]
    inputs = {key: PolicyFeature(FeatureType.VISUAL, (c, h, w)) for key in pipeline.sensor_image_keys}
    for key in cameras:
        fh, fw, fc = meta.features[key]["shape"]
        inputs[key] = PolicyFeature(FeatureType.VISUAL, (fc, fh, fw))
    inputs["observation.state"] = PolicyFeature(
        FeatureType.STATE, tuple(meta.features["observation.state"]["shape"])
    )
    outputs = {"action": PolicyFeature(FeatureType.ACTION, tuple(meta.features["action"]["shape"]))}
    return inputs, outputs


def policy_device(trainer_cfg: DictConfig) -> str:
    accelerator = trainer_cfg.get("accelerator", "cpu")
    if accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available()):
        return "cuda"
    return "cpu"


def trainer_kwargs(trainer_cfg: DictConfig) -> dict[str, Any]:
    """Lightning Trainer arguments; a ``strategy`` given as ``{_target_: ...}`` is instantiated."""
    kwargs = OmegaConf.to_container(trainer_cfg, resolve=True)
    if isinstance(kwargs.get("strategy"), dict):
        from hydra.utils import instantiate

        kwargs["strategy"] = instantiate(kwargs["strategy"])
    return kwargs


def make_callbacks(cfg: DictConfig) -> list[L.Callback]:
    """The ``callbacks`` group's entries, each instantiated from its ``_target_`` (null entries skipped)."""
    from hydra.utils import instantiate

    return [instantiate(node) for node in (cfg.get("callbacks") or {}).values() if node is not None]


def make_loggers(cfg: DictConfig) -> list:
    """The ``logger`` group's entries, each instantiated from its ``_target_`` (null entries skipped); a wandb
    run also gets the whole resolved config."""
    from hydra.utils import instantiate

    loggers = []
    for node in (cfg.get("logger") or {}).values():
        if node is None:
            continue
        make = instantiate(node, _partial_=True)  # config= below would clash with instantiate's own argument
        if str(node.get("_target_", "")).endswith("WandbLogger"):
            loggers.append(make(config=OmegaConf.to_container(cfg, resolve=True)))
        else:
            loggers.append(make())
    return loggers


def init_weights(policy: torch.nn.Module, folder: str | Path) -> None:
    """Start from an exported policy folder's weights (``init_from``): the architecture is this run's.

    Table III starts its few-shot adaptation from a pretrained OmniVLA (or VLA-RAW) policy while the
    preset still decides everything else, so every tensor must match by name and shape: a silent partial
    load would turn the pretrained baseline into a random one. Normalisation stats come from this run's data.
    """
    from safetensors import safe_open
    from safetensors.torch import load_model

    file = Path(folder).expanduser() / "model.safetensors"
    if not file.is_file():
        raise FileNotFoundError(
            f"init_from: {file} not found; init_from takes a policy folder written by training (<run>/policy)"
        )
    own = policy.state_dict()
    with safe_open(str(file), framework="pt") as f:
        shapes = {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}  # noqa: SIM118 (not a dict)
    wrong = [
        f"{k}: {shapes[k]} in the file, {tuple(own[k].shape)} here"
        for k in sorted(own.keys() & shapes.keys())
        if shapes[k] != tuple(own[k].shape)
    ]
    if wrong:
        raise ValueError(f"init_from: {file} does not fit this run's policy (shapes differ): {wrong[:10]}")
    missing, unexpected = load_model(policy, str(file), strict=False)
    if missing or unexpected:
        raise ValueError(
            f"init_from: {file} does not fit this run's policy (same sensors, representation keys and "
            f"backbone sizes needed): missing {sorted(missing)[:10]}, unexpected {sorted(unexpected)[:10]}"
        )
    log.info("init_from: %d weight tensors loaded from %s", len(shapes), file)


def build(cfg: DictConfig) -> tuple[OmniVLAModule, OmniVLADataModule]:
    """Everything ``train`` fits, without fitting: used by tests and benchmarks too."""
    start_weight, start_frames = cfg.train.get("start_frame_weight", 1.0), cfg.train.get("start_frames", 1)
    check_start_frames(start_weight, start_frames)  # before a dataset is generated
    backbone = build_plugin(BACKBONES, cfg.backbone, "backbone")
    backbone.preflight()
    pipeline = SensorPipeline.from_config(
        cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, rgb_key=cfg.data.rgb_key
    )
    source = resolve_source(cfg.data, cfg.sensor)
    datamodule = OmniVLADataModule(
        source,
        pipeline,
        chunk_size=1,
        batch_size=cfg.train.batch_size,
        num_workers=cfg.train.num_workers,
        val_fraction=cfg.data.val_fraction,
        seed=cfg.seed,
        memory_mb=cfg.train.get("memory_mb", 0),
        start_frame_weight=start_weight,
        start_frames=start_frames,
    )
    inputs, outputs = policy_features(datamodule.meta, pipeline)
    pipeline_cfg = OmegaConf.to_container(
        OmegaConf.create(
            {k: cfg[k] for k in ("representation", "segmenter", "prompter")} | {"rgb_key": cfg.data.rgb_key}
        ),
        resolve=True,
    )
    pipeline_cfg["sensor"] = copy.deepcopy(pipeline.spec["sensor"])  # the resolved sensor config
    if source.rigs is not None:  # simulated data: evaluation simulates the rigs it was recorded with
        pipeline_cfg["sim_rigs"] = copy.deepcopy(source.rigs)
    config = backbone.make_config(
        inputs, outputs, pipeline.sensor_image_keys, pipeline_cfg, policy_device(cfg.trainer)
    )
    datamodule.chunk_size = config.chunk_size
    policy = backbone.build_policy(config)
    if cfg.get("init_from"):
        init_weights(policy, user_path(cfg.init_from, "init_from"))
    backbone.add_adapters(policy)  # backbone.lora: after the weights it adapts are loaded
    preprocessor, postprocessor = backbone.make_processors(config, datamodule.meta.stats)
    module = OmniVLAModule(
        policy,
        preprocessor,
        postprocessor,
        max_steps=cfg.train.max_steps,
        state_dropout=cfg.train.get("state_dropout", 0.0),
        augment=planar_shift(int(cfg.train.get("planar_shift_px") or 0), source, inputs, pipeline),
        state_dropout_dims=state_dropout_dims(cfg.train.get("state_dropout_dims", "all"), source, inputs),
    )
    return module, datamodule


def state_dropout_dims(choice, source, inputs: dict) -> tuple[int, ...] | None:
    """``train.state_dropout_dims``: ``all`` (None), ``position`` (the state indices the source declares say
    where the arm is: the tabletop's x/y, MuJoCo's arm joints; all of it elsewhere, as logged) or a list of
    state indices."""
    size = inputs[OBS_STATE].shape[0]
    if choice is None or choice == "all":
        return None
    if choice == "position":
        if source.position_dims is None:
            log.warning(
                "train.state_dropout_dims=position: %s does not declare which state dimensions say where the "
                "arm is; the dropout hides the whole state (set train.state_dropout_dims=[i, ...] to choose)",
                source.repo_id,
            )
            return None
        return tuple(source.position_dims)
    is_list = isinstance(choice, Sequence) and not isinstance(choice, str)
    if not is_list or not all(isinstance(i, int) and 0 <= i < size for i in choice):
        raise ValueError(
            f"train.state_dropout_dims must be all, position or a list of state indices in [0, {size}), "
            f"got {choice!r}"
        )
    return tuple(choice)


def planar_shift(max_px: int, source, inputs: dict, pipeline: SensorPipeline) -> PlanarShift | None:
    """``train.planar_shift_px`` (:mod:`omnivla.data.augment`) where the data has a planar frame (the
    tabletop); data without one (MuJoCo's joint space, a recorded dataset) trains without it, as logged."""
    if max_px < 0:
        raise ValueError(f"train.planar_shift_px must be >= 0 (pixels), got {max_px}")
    if max_px == 0:
        return None
    if source.planar_frame is None:
        log.warning(
            "train.planar_shift_px=%d is not applied: %s has no planar frame (a top camera over a table "
            "with actions in its x/y); it trains without the augmentation",
            max_px,
            source.repo_id,
        )
        return None
    cameras = [k for k, ft in inputs.items() if ft.type is FeatureType.VISUAL]
    others = [k for k in cameras if k != pipeline.rgb_key and k not in pipeline.sensor_image_keys]
    if others:
        raise ValueError(
            f"train.planar_shift_px shifts the top camera's frame; the policy also sees {others}, which do "
            f"not move with it: set train.planar_shift_px=0"
        )
    return PlanarShift(source.planar_frame, max_px, tuple(cameras))


def train(cfg: DictConfig, out_dir: str | Path) -> dict[str, Any]:
    """Fit, checkpoint (Lightning, resumable with ckpt_path) and export a lerobot policy folder."""
    out_dir = Path(out_dir)
    L.seed_everything(cfg.seed, workers=True)
    module, datamodule = build(cfg)
    log.info(
        "parameters (frozen = total - trainable):\n%s",
        format_parameter_report(
            parameter_report(module.policy), getattr(module.policy, "parameter_notes", ())
        ),
    )
    trainer = L.Trainer(
        **trainer_kwargs(cfg.trainer),
        max_steps=cfg.train.max_steps,
        gradient_clip_val=module.policy.config.optimizer_grad_clip_norm,
        val_check_interval=cfg.train.get("val_check_interval"),
        check_val_every_n_epoch=None if cfg.train.get("val_check_interval") else 1,
        log_every_n_steps=cfg.train.log_every_n_steps,
        logger=make_loggers(cfg),
        callbacks=make_callbacks(cfg),
        default_root_dir=str(out_dir),
        enable_progress_bar=True,
    )
    trainer.fit(
        module, datamodule=datamodule, ckpt_path=optional_user_path(cfg.get("ckpt_path"), "ckpt_path")
    )
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    metrics["global_step"] = trainer.global_step
    return metrics
