"""``python evaluate.py checkpoint=outputs/.../policy task=thermal trials=25``: closed-loop evaluation.

Randomised placements (one seed per trial), the paper's metrics, a JSON per trial, a summary table
(``summary.md``, ``summary.json``) and the first ``videos`` rollouts as mp4 (RGB | the policy's sensor
images). ``sim=tabletop`` (default) runs the lightweight synthetic tabletop, ``sim=mujoco`` the MuJoCo SO-101
benchmark (with ``shift=drink|foam|towel``); every sensor is simulated by its forward model.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, ListConfig
from tqdm.auto import tqdm

from omnivla.eval.metrics import markdown_table, summarize
from omnivla.eval.rollout import run_trial
from omnivla.paths import user_path
from omnivla.sensors.rig import build_rig, simulated_rigs
from omnivla.sim.tabletop import TASKS, TabletopSim, check_candidates

log = logging.getLogger(__name__)


SIMS = ("tabletop", "mujoco")
#: tasks per simulator; ``all`` means the three sensor tasks
SIM_TASKS = {"tabletop": TASKS, "mujoco": (*TASKS, "pick_place")}
#: default episode length per simulator when ``max_steps`` is null
DEFAULT_STEPS = {"tabletop": 40, "mujoco": 80}


def task_list(task: Any, sim: str = "tabletop") -> list[str]:
    known = SIM_TASKS[sim]
    tasks = list(task) if isinstance(task, list | tuple | ListConfig) else [str(task)]
    tasks = list(TASKS) if tasks == ["all"] else tasks
    unknown = [t for t in tasks if t not in known]
    if unknown:
        raise ValueError(f"unknown task(s) {unknown} for sim={sim}; tasks: {', '.join(known)} (or all)")
    return tasks


def check_sensors(policy, tasks: list[str]) -> None:
    """Each task is solvable only with its own sensor; an RGB-only policy (VLA-RGB) is evaluated as is."""
    if policy.pipeline.mode == "rgb":
        return
    have = sorted(policy.pipeline.sensors)
    for task in tasks:
        if (
            task in TASKS and task not in have
        ):  # pick_place needs no sensor  # the task is named after the sensor it needs
            raise ValueError(f"task '{task}' needs the '{task}' sensor; the checkpoint's sensors are {have}")


def simulated_sensors(policy) -> dict:
    """The rigs the checkpoint's data was simulated with (``omnivla_pipeline["sim_rigs"]``), else its
    configured sensors' rigs; every other task sensor at its plugin's defaults (the scene needs them all)."""
    spec = policy.policy.config.omnivla_pipeline or {}
    rigs = spec.get("sim_rigs") or simulated_rigs(spec.get("sensor"), [])
    rigs = {name: {"plugin": name} for name in TASKS} | dict(rigs)
    return {name: build_rig(name, rig) for name, rig in rigs.items()}


def make_sim(name: str, policy, max_steps: int, fps: int, shift: str | None, candidates: int | None = None):
    """The simulator at the policy's image size (and, for MuJoCo, with the cameras the policy reads)."""
    _, h, w = policy.policy.config.input_features[policy.pipeline.rgb_key].shape
    sensors = simulated_sensors(policy)
    if name == "tabletop":
        return TabletopSim(
            sensors, image_size=(h, w), episode_length=max(max_steps, 2), fps=fps, candidates=candidates
        )
    from omnivla.sim.mujoco.env import CAMERAS, MujocoSim, camera_key

    features = policy.policy.config.input_features
    cameras = [c for c in CAMERAS if camera_key(c) in features]
    rgb = policy.pipeline.rgb_key
    cameras.sort(key=lambda c: camera_key(c) != rgb)  # the sensors' calibration camera first
    if not cameras:
        raise ValueError(f"sim=mujoco: the checkpoint reads none of the cameras {list(CAMERAS)}")
    return MujocoSim(sensors, (h, w), max(max_steps, 10), fps, cameras=tuple(cameras), shift=shift)


def check_action_space(policy, sim, sim_name: str) -> None:
    """A policy trained on one simulator's actions cannot drive another's (gripper xyz vs joint targets)."""
    want = sim.action_bounds()[0].shape[0]
    have = policy.policy.config.output_features["action"].shape[0]
    if have != want:
        raise ValueError(
            f"the checkpoint's action has {have} dimensions, sim={sim_name} takes {want}; evaluate a "
            f"checkpoint trained on {'data=mujoco' if sim_name == 'mujoco' else 'the tabletop'} data"
        )


def scene_options(cfg: DictConfig, prefix: str = "") -> tuple[str, int | None]:
    """The simulator's name and the fixed candidate count, checked against each other and ``shift``; errors
    name the keys with ``prefix`` (``eval.`` for a training run's own evaluation, checked before training)."""
    sim_name = cfg.get("sim") or "tabletop"
    if sim_name not in SIMS:
        raise ValueError(f"{prefix}sim: unknown '{sim_name}'; choose from {', '.join(SIMS)}")
    if cfg.get("shift") and sim_name != "mujoco":
        raise ValueError(f"{prefix}shift={cfg.shift} needs sim=mujoco (the tabletop has no shifted scenes)")
    candidates = check_candidates(cfg.get("candidates"), f"{prefix}candidates")
    if candidates is not None and sim_name != "tabletop":
        raise ValueError(f"{prefix}candidates={candidates} needs sim=tabletop (MuJoCo scenes set their own)")
    return sim_name, candidates


def evaluate(cfg: DictConfig, out_dir: str | Path) -> dict[str, Any]:
    from omnivla.inference import OmniVLAPolicy

    out_dir = Path(out_dir)
    sim_name, candidates = scene_options(cfg)
    tasks = task_list(cfg.task, sim_name)
    max_steps = int(cfg.max_steps or DEFAULT_STEPS[sim_name])
    # as on the robot: phrases refreshed in a background thread the control loop never waits for (stopped by
    # policy.close()), the segmenter run on every n-th control step
    policy = OmniVLAPolicy.from_pretrained(
        user_path(cfg.checkpoint, "checkpoint"),
        device=cfg.get("device"),
        missing_sensor=cfg.missing_sensor,
        prompt_refresh_s=cfg.get("prompt_refresh_s"),
        segment_every=int(cfg.get("segment_every") or 1),
        n_action_steps=cfg.get("n_action_steps"),
        denoising_steps=cfg.get("denoising_steps"),
    )
    check_sensors(policy, tasks)
    sim = make_sim(sim_name, policy, max_steps, cfg.fps, cfg.get("shift"), candidates)
    check_action_space(policy, sim, sim_name)
    results = []
    try:
        with tqdm(total=len(tasks) * cfg.trials, desc="trials", unit="trial") as bar:
            for task in tasks:
                for i in range(cfg.trials):
                    video = out_dir / "videos" / f"{task}_{i:03d}.mp4" if i < cfg.videos else None
                    # the flow-matching noise too: a trial scores the same standalone and after training
                    torch.manual_seed(cfg.seed + i)
                    result = run_trial(policy, sim, task, cfg.seed + i, max_steps, video=video)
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
