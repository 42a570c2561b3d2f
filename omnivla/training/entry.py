"""What train.py runs inside Hydra: one job (training, then the optional closed-loop evaluation), with its
failure recorded so a multirun goes on."""

from __future__ import annotations

import json
import logging
import sys
import traceback
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from omnivla.data.configured import CONF
from omnivla.eval.metrics import METRIC_KEYS

log = logging.getLogger("omnivla")

# conf/evaluate.yaml gives the evaluation defaults, so `eval:` in a training run means what evaluate.py means
EVALUATE_YAML = CONF / "evaluate.yaml"


def _finish_wandb(exit_code: int) -> None:
    """Close the run's wandb run, if it has one; a run that never imported wandb (logger=csv) has none, and
    importing it only to ask would cost every such process more than a second."""
    wandb = sys.modules.get("wandb")
    if wandb is not None and wandb.run is not None:
        wandb.finish(exit_code=exit_code)


def eval_tasks(cfg: DictConfig) -> list[str]:
    """``task: auto``: the run's sensors (tasks are named after the sensor they need).

    A VLA-RGB run (representation=rgb) trained with sensor=thermal is evaluated on the thermal task, like
    the paper's RGB baseline.
    """
    return [str(name) for name in cfg.sensor]


def eval_config(cfg: DictConfig, run_dir: Path) -> DictConfig:
    """conf/evaluate.yaml's keys (without its hydra block), then ``cfg.eval``, for ``<run_dir>/policy``.

    Checked before training starts, so a typo in ``eval`` fails in seconds rather than after the fit.
    """
    if not isinstance(cfg.eval, DictConfig):
        raise ValueError(f"eval must be null or a dict of conf/evaluate.yaml keys, got {cfg.eval!r}")
    defaults = OmegaConf.load(EVALUATE_YAML)
    defaults.pop("hydra", None)
    requested = OmegaConf.to_container(cfg.eval, resolve=True)
    allowed = set(defaults) - {"checkpoint"}  # the checkpoint is this run's policy
    unknown = sorted(set(requested) - allowed)
    if unknown:
        raise ValueError(f"eval: unknown key(s) {unknown}; keys: {', '.join(sorted(allowed))}")
    merged = OmegaConf.merge(defaults, {"task": "auto"}, requested, {"checkpoint": str(run_dir / "policy")})
    if merged.task == "auto":
        merged.task = eval_tasks(cfg)
    if merged.get("candidates") is None and cfg.data.get("candidates") is not None:
        merged.candidates = cfg.data.candidates  # scenes like the ones it trained on
    from omnivla.eval.evaluate import scene_options

    scene_options(merged, "eval.")
    if merged.get("n_action_steps") is not None:  # its upper bound, the chunk, is checked at evaluation
        from omnivla.inference import check_action_steps

        check_action_steps(merged.n_action_steps, key="eval.n_action_steps")
    if merged.get("denoising_steps") is not None:
        from omnivla.inference import check_denoising_steps

        check_denoising_steps(merged.denoising_steps, key="eval.denoising_steps")
    if merged.get("device") is None:
        from omnivla.training.train import policy_device

        merged.device = "cuda" if policy_device(cfg.trainer) == "cuda" else None  # bf16 where it trained
    return merged


def eval_metrics(summary: dict[str, dict[str, Any]]) -> dict[str, float]:
    """``eval/<task>/<metric>`` for metrics.json and the wandb summary."""
    return {
        f"eval/{task}/{key}": float(m[key]) for task, m in summary.items() for key in METRIC_KEYS if key in m
    }


def _is_global_zero() -> bool:
    from lightning.pytorch.utilities.rank_zero import rank_zero_only

    return getattr(rank_zero_only, "rank", 0) == 0


def _log_wandb_summary(values: dict[str, float]) -> None:
    try:
        import wandb
    except ImportError:
        return
    if wandb.run is not None:
        wandb.run.summary.update(values)


def push(cfg: DictConfig, out_dir: Path, sharing, api) -> None:
    """The run's policy folder to ``hub.repo_id``; with ``hub.dataset_repo_id``, the dataset it trained on."""
    from omnivla.training import hub

    hub.push_policy(out_dir / "policy", sharing, api)
    if sharing.dataset_repo_id:
        from omnivla.data.sources import resolve_source

        hub.push_dataset(resolve_source(cfg.data, cfg.sensor).root, sharing, api)


def run(cfg: DictConfig) -> float | None:
    """Train one job, then evaluate it when ``eval`` is set; return ``optimized_metric`` (for sweepers).

    A failure (training or evaluation) is logged and re-raised. Hydra's launcher catches the re-raised
    exception per job, so the other jobs of a multirun still run; the wandb run is closed with a failing
    exit code and ``FAILED.txt`` keeps the traceback. Evaluation writes ``<run>/eval/`` (summary.json) and
    runs on rank 0 only.
    """
    from omnivla.training import hub
    from omnivla.training.train import train

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        evaluation = eval_config(cfg, out_dir) if cfg.get("eval") is not None else None
        sharing = hub.HubSettings.from_config(cfg.get("hub"))
        api = hub.hub_api() if sharing.push else None
        hub.check_can_push(sharing, api)  # before the fit: a push that cannot happen fails in seconds
        metrics = train(cfg, out_dir)
        if _is_global_zero():  # ranks share the run folder: one writes metrics.json, pushes and evaluates
            (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
            if sharing.push:
                push(cfg, out_dir, sharing, api)
            if evaluation is not None:
                from omnivla.eval.evaluate import evaluate

                log.info("evaluating %s on %s", evaluation.checkpoint, evaluation.task)
                summary = evaluate(evaluation, out_dir / "eval")
                scores = eval_metrics(summary)
                metrics |= scores
                (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
                _log_wandb_summary(scores)
    except BaseException as exc:
        if _is_global_zero():  # ranks share the run folder
            (out_dir / "FAILED.txt").write_text("".join(traceback.format_exception(exc)))
        log.error("job failed (%s: %s); traceback in %s", type(exc).__name__, exc, out_dir / "FAILED.txt")
        _finish_wandb(exit_code=1)
        raise
    _finish_wandb(exit_code=0)
    log.info("done: %s -> %s", {k: round(v, 4) for k, v in metrics.items()}, out_dir)
    return optimized(metrics, cfg.get("optimized_metric"))


def optimized(metrics: dict[str, float], key: str | None) -> float | None:
    """The value a sweeper optimises: ``optimized_metric`` of the run's metrics (train/loss by default)."""
    if key is None:
        return metrics.get("train/loss")
    if key not in metrics:
        raise KeyError(f"optimized_metric: '{key}' is not a metric of this run; it has {sorted(metrics)}")
    return metrics[key]
