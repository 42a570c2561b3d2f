"""Every option of every config group composes with the compose API and builds its plugin."""

from pathlib import Path

import pytest

from omnivla.perception.pipeline import SensorPipeline, build_plugin
from omnivla.registry import BACKBONES
from tests.conftest import CONF, compose_config

GROUPS = [
    "sensor",
    "representation",
    "segmenter",
    "prompter",
    "backbone",
    "data",
    "trainer",
    "logger",
    "preset",
    "callbacks",
]


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize(("group", "option"), [(g, o) for g in GROUPS for o in options(g)])
def test_option_composes_and_builds(group, option, tmp_path):
    overrides = [f"{group}={option}"]
    if option == "lerobot":
        overrides.append("data.repo_id=user/some_dataset")
    cfg = compose_config(overrides, tmp_path)
    assert cfg.hydra.runtime.choices[group] == option
    pipeline = SensorPipeline.from_config(
        cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, rgb_key=cfg.data.rgb_key
    )
    assert set(pipeline.sensors) == set(cfg.sensor)
    backbone = build_plugin(BACKBONES, cfg.backbone, "backbone")
    assert backbone.registry_name == cfg.backbone.plugin
    # every interpolation resolves (run name, wandb tags and group)
    assert cfg.run_name and all(cfg.logger.wandb.tags) if cfg.logger.get("wandb") else cfg.run_name


def test_sensor_all_is_the_three_sensors(tmp_path):
    cfg = compose_config(["sensor=all"], tmp_path)
    assert list(cfg.sensor) == ["thermal", "mmwave", "acoustic"]


def test_paper_preset_is_one_override_away(tmp_path):
    cfg = compose_config(["preset=paper", "backbone=pi0"], tmp_path)
    assert cfg.backbone.pretrained == "lerobot/pi0_base" and cfg.backbone.tiny is None
    assert cfg.train.max_steps == 50_000 and cfg.train.batch_size == 32
    assert cfg.trainer.precision == "bf16-mixed" and cfg.trainer.accelerator == "gpu"


@pytest.mark.parametrize("experiment", sorted(p.stem for p in (CONF / "experiment").glob("*.yaml")))
def test_experiment_configs_compose(experiment, tmp_path):
    cfg = compose_config([f"experiment={experiment}"], tmp_path)
    assert cfg.experiment_name == experiment
    assert cfg.hydra.sweeper.params


def test_every_yaml_is_reachable():
    """Each YAML is a main config (train, evaluate, record, deploy) or an option of a group one of their
    defaults lists names (Hydra's own groups, e.g. hydra/launcher, included)."""
    import yaml

    named = set()
    for main in ("train", "record", "deploy"):
        defaults = yaml.safe_load((CONF / f"{main}.yaml").read_text())["defaults"]
        named |= {next(iter(d)).removeprefix("override ") for d in defaults if isinstance(d, dict)}
    for path in CONF.rglob("*.yaml"):
        group = path.parent.relative_to(CONF).as_posix()
        assert path.parent == CONF or group in named or group.startswith("hydra/"), Path(path)
    assert {*GROUPS, "experiment", "hparams_search"} <= named


def test_fsdp_trainer_wraps_each_transformer_block(tmp_path):
    from lightning.pytorch.strategies import FSDPStrategy
    from torch import nn

    from omnivla.training.strategies import is_transformer_block
    from omnivla.training.train import trainer_kwargs

    cfg = compose_config(["trainer=fsdp", "backbone=pi0"], tmp_path)
    strategy = trainer_kwargs(cfg.trainer)["strategy"]
    assert isinstance(strategy, FSDPStrategy)
    assert strategy.kwargs["use_orig_params"] is True  # frozen vision encoder next to trainable layers

    GemmaDecoderLayer = type("GemmaDecoderLayer", (nn.Module,), {})  # noqa: N806
    SiglipEncoderLayer = type("SiglipEncoderLayer", (nn.Module,), {})  # noqa: N806
    assert is_transformer_block(GemmaDecoderLayer()) and is_transformer_block(SiglipEncoderLayer())
    assert not is_transformer_block(nn.Linear(2, 2))


# The overrides README and docs/ARCHITECTURE.md document, exactly as written (no +).
DOCUMENTED_POLICY_OVERRIDES = {
    "smolvla": {
        "freeze_vision_encoder": ("false", False),
        "train_expert_only": ("true", True),
        "train_last_vlm_kv": ("true", True),
        "compile_model": ("true", True),
    },
    "pi0": {
        "freeze_vision_encoder": ("false", False),
        "mask_padded_actions": ("false", False),
        "gradient_checkpointing": ("true", True),
        "compile_model": ("true", True),
    },
}


@pytest.mark.parametrize("preset", ["tiny", "paper"])
@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_documented_policy_overrides_work_as_written(backbone, preset, tmp_path):
    for field, (text, value) in DOCUMENTED_POLICY_OVERRIDES[backbone].items():
        cfg = compose_config([f"preset={preset}", f"backbone={backbone}", f"backbone.policy.{field}={text}"])
        plugin = build_plugin(BACKBONES, cfg.backbone, "backbone")
        assert plugin.policy_overrides == {field: value}


def test_tiny_schedule_applies_to_the_tiny_backbone_and_a_user_override_wins(tmp_path):
    cfg = compose_config(["backbone.policy.chunk_size=6", f"backbone.assets_dir={tmp_path}"])
    plugin = build_plugin(BACKBONES, cfg.backbone, "backbone")
    config = plugin.make_config({}, {}, [], {}, "cpu")
    assert config.chunk_size == 6  # the user's value over the tiny schedule's 10
    assert config.n_action_steps == 6  # the tiny schedule runs each chunk whole, whatever its length
    assert config.optimizer_lr == cfg.backbone.tiny_policy.optimizer_lr
    cfg = compose_config(["backbone.policy.n_action_steps=3", f"backbone.assets_dir={tmp_path}"])
    config = build_plugin(BACKBONES, cfg.backbone, "backbone").make_config({}, {}, [], {}, "cpu")
    assert (config.chunk_size, config.n_action_steps) == (cfg.backbone.tiny_policy.chunk_size, 3)


def test_preset_tiny_trains_each_backbone_with_its_own_batch_and_a_user_batch_wins(tmp_path):
    """Pi0's tiny recipe trains with batches of 64, SmolVLA's with 32 (README, "Learning at CPU scale");
    a backbone config without ``tiny_batch_size`` gets 32; train.batch_size on the command line and
    preset=paper's own batch are never replaced."""

    def batch(*overrides: str) -> int:
        return compose_config(["preset=tiny", *overrides]).train.batch_size

    assert batch("backbone=smolvla") == 32 and batch("backbone=pi0") == 64
    assert batch("backbone=pi0", "train.batch_size=16") == 16
    assert batch("backbone=pi0", "~backbone.tiny_batch_size") == 32
    assert compose_config(["preset=paper", "backbone=pi0"]).train.batch_size == 32
    cfg = compose_config(["preset=tiny", "backbone=pi0", f"backbone.assets_dir={tmp_path}"])
    assert build_plugin(BACKBONES, cfg.backbone, "backbone").tiny_batch_size == 64


def tiny_learning_rates(backbone: str, tmp_path: Path, overrides: list[str]) -> tuple[list[float], float]:
    """The learning rate of every step of a tiny run, from the module's own optimizer and scheduler."""
    import torch

    from omnivla.training.module import OmniVLAModule

    overrides = ["preset=tiny", f"backbone={backbone}", f"backbone.assets_dir={tmp_path}", *overrides]
    cfg = compose_config(overrides)
    config = build_plugin(BACKBONES, cfg.backbone, "backbone").make_config({}, {}, [], {}, "cpu")

    class Policy(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.config = config
            self.weight = torch.nn.Parameter(torch.zeros(1))

    module = OmniVLAModule(Policy(), None, None, max_steps=cfg.train.max_steps)
    schedule = module.configure_optimizers()
    optimizer, scheduler = schedule["optimizer"], schedule["lr_scheduler"]["scheduler"]
    rates = []
    for _ in range(cfg.train.max_steps + 1):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        scheduler.step()
    return rates, config.optimizer_lr


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
@pytest.mark.parametrize("max_steps", [1500, 600])
def test_the_tiny_schedule_warms_up_over_its_steps_then_decays_to_the_end_of_training(
    backbone, max_steps, tmp_path
):
    # lerobot shrinks warm-up and decay by max_steps / scheduler_decay_steps: 100 warm-up steps of a
    # 30000-step schedule would become none in a 1500-step run
    rates, peak = tiny_learning_rates(backbone, tmp_path, [f"train.max_steps={max_steps}"])
    warmup = 100
    assert rates[0] < 0.02 * peak  # starts near zero, not at the peak
    assert rates[warmup // 2] == pytest.approx(peak / 2, rel=0.05)  # linear: half way at half the warm-up
    assert abs(rates.index(max(rates)) - warmup) <= 1 and max(rates) == pytest.approx(peak, rel=0.02)
    assert all(a < b for a, b in zip(rates[: warmup - 1], rates[1:warmup], strict=True))  # rising throughout
    # lerobot's cosine runs over the whole training (from step 0): half the peak half way through
    assert rates[max_steps // 2] == pytest.approx(peak / 2, rel=0.05)
    assert rates[max_steps] < 0.01 * peak  # decayed by the last step, whatever max_steps is


def test_a_list_of_sensors_names_the_run_and_its_wandb_group(tmp_path):
    cfg = compose_config(["sensor=[thermal,mmwave]"], tmp_path)
    assert cfg.run_name == "smolvla-thermal+mmwave-masked"  # not "smolvla-None-masked"
    assert (
        cfg.logger.wandb.group == "smolvla-thermal+mmwave"
        and "sensor:thermal+mmwave" in cfg.logger.wandb.tags
    )
    assert compose_config(["sensor=all"], tmp_path).run_name == "smolvla-all-masked"


def test_callbacks_are_instantiated_from_the_group_and_one_can_be_removed(tmp_path):
    from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint

    from omnivla.training.callbacks import ExportPolicy, PlotMetrics, PreviewImages
    from omnivla.training.train import make_callbacks

    cfg = compose_config(["train.checkpoint_every_n_steps=7"], tmp_path)
    built = make_callbacks(cfg)
    kinds = [type(c) for c in built]
    assert kinds == [ModelCheckpoint, LearningRateMonitor, ExportPolicy, PreviewImages, PlotMetrics]
    checkpoint = built[0]
    assert checkpoint.dirpath == str(tmp_path / "checkpoints") and checkpoint._every_n_train_steps == 7
    assert built[2].folder == tmp_path / "policy"
    fewer = make_callbacks(compose_config(["~callbacks.preview"], tmp_path))
    assert PreviewImages not in [type(c) for c in fewer] and len(fewer) == 4
