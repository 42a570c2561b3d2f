"""``python evaluate.py checkpoint=outputs/.../policy task=thermal trials=25``: closed-loop evaluation.

Randomised placements (one seed per trial), the paper's metrics, a JSON per trial, a summary table
(``summary.md``, ``summary.json``) and the first ``videos`` rollouts as mp4 (RGB | the policy's sensor
images). Runs on the lightweight synthetic tabletop; every sensor is simulated by its forward model.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig
from tqdm.auto import tqdm

from omnivla.eval.metrics import markdown_table, summarize
from omnivla.eval.rollout import run_trial
from omnivla.registry import SENSORS
from omnivla.sim.tabletop import TASKS, TabletopSim

log = logging.getLogger(__name__)


def task_list(task: Any) -> list[str]:
    tasks = list(task) if isinstance(task, list | tuple | ListConfig) else [str(task)]
    tasks = list(TASKS) if tasks == ["all"] else tasks
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise ValueError(f"unknown task(s) {unknown}; tasks: {', '.join(TASKS)} (or all)")
    return tasks


def check_sensors(policy, tasks: list[str]) -> None:
    """Each task is solvable only with its own sensor; an RGB-only policy (VLA-RGB) is evaluated as is."""
    if policy.pipeline.mode == "rgb":
        return
    have = sorted(policy.pipeline.sensors)
    for task in tasks:
        if task not in have:  # the task is named after the sensor it needs
            raise ValueError(f"task '{task}' needs the '{task}' sensor; the checkpoint's sensors are {have}")


def evaluate(cfg: DictConfig, out_dir: str | Path) -> dict[str, Any]:
    from omnivla.inference import OmniVLAPolicy

    out_dir = Path(out_dir)
    tasks = task_list(cfg.task)
    policy = OmniVLAPolicy.from_pretrained(
        cfg.checkpoint, device=cfg.get("device"), missing_sensor=cfg.missing_sensor
    )
    check_sensors(policy, tasks)
    _, h, w = policy.policy.config.input_features[policy.pipeline.rgb_key].shape
    sensors = {name: SENSORS.build(name) for name in TASKS}  # the synthetic rig; the policy reads its own
    sim = TabletopSim(sensors, image_size=(h, w), episode_length=max(cfg.max_steps, 2), fps=cfg.fps)
    results = []
    try:
        with tqdm(total=len(tasks) * cfg.trials, desc="trials", unit="trial") as bar:
            for task in tasks:
                for i in range(cfg.trials):
                    video = out_dir / "videos" / f"{task}_{i:03d}.mp4" if i < cfg.videos else None
                    result = run_trial(policy, sim, task, cfg.seed + i, cfg.max_steps, video=video)
                    results.append(result)
                    trial_file = out_dir / "trials" / f"{task}_{i:03d}.json"
                    trial_file.parent.mkdir(parents=True, exist_ok=True)
                    trial_file.write_text(json.dumps(result.to_json(), indent=2))
                    bar.update()
    finally:
        policy.close()  # a refreshing prompter's thread
    summary = summarize(results)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    table = markdown_table(summary)
    (out_dir / "summary.md").write_text(f"# {cfg.checkpoint}\n\n{table}\n")
    log.info("evaluation of %s:\n%s", cfg.checkpoint, table)
    return summary
