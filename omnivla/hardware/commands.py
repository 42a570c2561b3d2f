"""The record and deploy commands (``record.py``, ``deploy.py``) from their Hydra configs."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from omnivla.hardware.build import make_arm, make_teleop, sensor_rigs
from omnivla.hardware.recording import DatasetSpec, Recorder, RecordReport

log = logging.getLogger(__name__)


def dataset_spec(cfg: DictConfig) -> DatasetSpec:
    d = cfg.dataset
    if int(d.fps) <= 0 or float(d.episode_time_s) <= 0 or int(d.num_episodes) <= 0:
        raise ValueError("dataset.fps, dataset.episode_time_s and dataset.num_episodes must be positive")
    return DatasetSpec(
        repo_id=str(d.repo_id),
        root=Path(str(d.root)).expanduser(),
        fps=int(d.fps),
        num_episodes=int(d.num_episodes),
        episode_time_s=float(d.episode_time_s),
        reset_time_s=float(d.reset_time_s),
        single_task=d.get("single_task"),
        tasks=tuple(d.get("tasks") or ()),
        use_video=bool(d.get("video", False)),
    )


def record_command(cfg: DictConfig) -> RecordReport:
    """Record ``dataset.num_episodes`` episodes (see :mod:`omnivla.hardware.recording`)."""
    spec = dataset_spec(cfg)
    robot_cfg = OmegaConf.to_container(cfg.robot, resolve=True)
    if robot_cfg.get("type") == "omnivla_mujoco_so101":
        if robot_cfg.get("fps") is None:  # simulated time per command: the control rate
            robot_cfg["fps"] = spec.fps
        if int(robot_cfg["fps"]) != spec.fps:
            raise ValueError(f"robot.fps ({robot_cfg['fps']}) must equal dataset.fps ({spec.fps})")
    arm = make_arm(robot_cfg, sensor_rigs(cfg.sensor), cfg.drivers, cfg.max_age_s)
    teleop = make_teleop(OmegaConf.to_container(cfg.teleop, resolve=True))
    listener, events = (None, None)
    if cfg.get("keyboard", True):
        from lerobot.utils.keyboard_input import init_keyboard_listener

        listener, events = init_keyboard_listener()
    try:
        report = Recorder(arm, teleop, spec, resume=bool(cfg.resume), events=events).run()
    finally:
        if listener is not None:
            listener.stop()
    stale = {n: c for n, c in report.stale_frames.items() if c}
    print(
        f"recorded {report.episodes} episode(s), {report.frames} frames into {report.root}"
        + (f"; stale frames per stream: {stale}" if stale else "")
        + (f"; {report.overruns} ticks overran the period" if report.overruns else "")
    )
    return report


def safety_limits(cfg: DictConfig, n_motors: int):
    from omnivla.deploy import SafetyLimits
    from omnivla.sim.mujoco import so101

    if cfg.get("limits"):
        low, high = (np.asarray(cfg.limits[k], dtype=np.float32) for k in ("low", "high"))
    else:
        low, high = so101.action_bounds()
    step = np.asarray(cfg.max_step, dtype=np.float32)
    for name, value in (("limits.low", low), ("limits.high", high), ("max_step", step)):
        if value.shape != (n_motors,):
            raise ValueError(f"{name}: {value.shape[0]} values for the robot's {n_motors} motors")
    if np.any(low >= high) or np.any(step <= 0):
        raise ValueError("limits: need low < high and max_step > 0 for every motor")
    return SafetyLimits(low, high, step)


def deploy_command(cfg: DictConfig, out_dir: str | Path) -> dict[str, Any]:
    """Drive ``robot`` with the checkpoint for ``duration_s``; writes ``deploy.json`` (per-stage p50/p99,
    deadline misses, why it stopped and, on the simulated robot, the task's outcome), ``ticks.csv`` (each
    tick's observation read and whole tick) and ``chunks.csv`` (each chunk's stages and delay)."""
    from omnivla.deploy import ControlLoop, summary
    from omnivla.inference import OmniVLAPolicy, denoising_steps_of
    from omnivla.sensors.rig import simulated_rigs

    policy = OmniVLAPolicy.from_pretrained(
        Path(str(cfg.checkpoint)).expanduser(),
        device=cfg.get("device"),
        prompt_refresh_s=cfg.get("prompt_refresh_s"),
        segment_every=int(cfg.get("segment_every") or 1),
        n_action_steps=cfg.get("n_action_steps"),
        denoising_steps=cfg.get("denoising_steps"),
    )
    rtc = cfg.get("rtc") or {}
    if rtc.get("enabled"):
        policy.enable_rtc(int(rtc.get("execution_horizon", 10)), float(rtc.get("max_guidance_weight", 10.0)))
    spec = policy.policy.config.omnivla_pipeline or {}
    rigs = sensor_rigs(spec.get("sensor") or {})
    robot_cfg = OmegaConf.to_container(cfg.robot, resolve=True)
    if robot_cfg.get("type") == "omnivla_mujoco_so101":  # simulate what the checkpoint was trained on
        _, h, w = policy.policy.config.input_features[policy.pipeline.rgb_key].shape
        robot_cfg |= {"image_size": [h, w], "fps": int(cfg.rate_hz)}
        robot_cfg.setdefault("sensors", spec.get("sim_rigs") or simulated_rigs(spec.get("sensor"), []))
    arm = make_arm(robot_cfg, rigs, cfg.drivers, cfg.max_age_s)
    want = policy.policy.config.output_features["action"].shape[0]
    if want != len(arm.motors):
        raise ValueError(f"the checkpoint's action has {want} values; the robot's motors are {arm.motors}")
    limits = safety_limits(cfg, len(arm.motors))
    loop = ControlLoop(
        policy,
        arm,
        limits,
        rate_hz=float(cfg.rate_hz),
        max_age_s=float(cfg.max_age_s),
        max_missed=int(cfg.max_missed),
        n_action_steps=int(policy.policy.config.n_action_steps),
    )
    arm.connect()
    try:
        task = cfg.get("task") or getattr(arm.robot, "instruction", None)
        if not task:
            raise ValueError('task: the instruction the policy follows, e.g. task="pick up the cold can"')
        report = loop.run(str(task), ticks=int(round(float(cfg.duration_s) * float(cfg.rate_hz))))
        result = summary(report, float(cfg.rate_hz)) | {
            "task": task,
            "n_action_steps": loop.n_action_steps,
            "denoising_steps": denoising_steps_of(policy.policy),
        }
        if hasattr(arm.robot, "outcome"):
            result["outcome"] = arm.robot.outcome()
    finally:
        arm.disconnect()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "deploy.json").write_text(json.dumps(result, indent=2, default=str))
    write_timings(report, out)
    stages = ", ".join(f"{k} {v['p50_ms']:.1f}/{v['p99_ms']:.1f}" for k, v in result["stages"].items())
    print(
        f"{result['ticks']} ticks at {result['achieved_hz']:.1f} Hz (target {result['target_hz']:g}), "
        f"{result['missed_deadlines']} missed deadlines; stages p50/p99 ms: {stages}"
        + (
            f"; real-time chunking, chunk delay max {result['chunk_delay_ticks']['max']} ticks"
            if result["rtc"]
            else ""
        )
        + (f"; stopped: {result['stopped']}" if result["stopped"] else "")
        + (f"; outcome: {result['outcome']}" if "outcome" in result else "")
    )
    print(json.dumps({k: result[k] for k in ("ticks", "achieved_hz", "missed_pct", "stopped")}))
    return result


def write_timings(report, out: Path) -> None:
    """Per tick and per chunk timings of a loop, in milliseconds, as CSV."""
    import csv

    with (out / "ticks.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["tick", "read_ms", "tick_ms"])
        for i, (read, tick) in enumerate(zip(report.read_s[1:], report.tick_s, strict=False)):
            writer.writerow([i, f"{read * 1e3:.3f}", f"{tick * 1e3:.3f}"])
    stages = list(report.stages_s)
    with (out / "chunks.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["chunk", "delay_ticks", *(f"{s}_ms" for s in stages)])
        for i in range(report.chunks):
            times = [report.stages_s[s][i] * 1e3 if i < len(report.stages_s[s]) else "" for s in stages]
            delay = report.delays[i] if i < len(report.delays) else ""
            writer.writerow([i, delay, *(f"{t:.3f}" if t != "" else "" for t in times)])
