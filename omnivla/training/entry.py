"""What train.py runs inside Hydra: one job, with its failure recorded so a multirun goes on."""

from __future__ import annotations

import json
import logging
import traceback
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

log = logging.getLogger("omnivla")


def _finish_wandb(exit_code: int) -> None:
    try:
        import wandb
    except ImportError:
        return
    if wandb.run is not None:
        wandb.finish(exit_code=exit_code)


def run(cfg: DictConfig) -> float | None:
    """Train one job; return the final train loss (for sweepers). A failure is logged and re-raised.

    Hydra's launcher catches the re-raised exception per job, so the other jobs of a multirun still run;
    the wandb run is closed with a failing exit code and ``FAILED.txt`` keeps the traceback.
    """
    from omnivla.training.train import train

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        metrics = train(cfg, out_dir)
    except BaseException as exc:
        (out_dir / "FAILED.txt").write_text("".join(traceback.format_exception(exc)))
        log.error("job failed (%s: %s); traceback in %s", type(exc).__name__, exc, out_dir / "FAILED.txt")
        _finish_wandb(exit_code=1)
        raise
    _finish_wandb(exit_code=0)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    log.info("done: %s -> %s", {k: round(v, 4) for k, v in metrics.items()}, out_dir)
    return metrics.get("train/loss")
