"""Nothing is lost when a process dies: the real commands run in a subprocess and are killed with SIGKILL
(no handler runs), then rerun. Training resumes its step count from last.ckpt; dataset generation and
precompute complete to exactly what an uninterrupted run writes; a killed sweep job is reported incomplete
while the sweep's other jobs and the report still work."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT
from tests.helpers import warm

ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "offline", "PYTHONPATH": str(ROOT)}


def kill_when(args: list[str], ready: Callable[[], bool], cwd: Path, timeout: float = 300) -> None:
    """Start ``args``, SIGKILL its process group as soon as ``ready()`` holds (fail if it never does)."""
    proc = warm.popen(
        args, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            if proc.poll() is not None:
                error = proc.stderr.read()[-3000:]
                pytest.fail(f"{args[:3]} ended (rc {proc.returncode}) before the kill point: {error}")
            if time.monotonic() > deadline:
                pytest.fail(f"{args[:3]}: kill point not reached in {timeout} s")
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL or proc.returncode == 0


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    out = warm.run(args, cwd=cwd, env=ENV, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    return out


def columns(root: Path, repo_id: str) -> dict[str, np.ndarray]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rows = LeRobotDataset(repo_id, root=root).hf_dataset.with_format("numpy")
    return {name: np.stack(list(rows[name])) for name in rows.column_names}


def assert_same_data(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_training_killed_resumes_from_last_checkpoint_losing_at_most_one_interval(tiny_overrides, tmp_path):
    import torch

    every, steps = 4, 40
    args = [*tiny_overrides, f"train.max_steps={steps}", f"train.checkpoint_every_n_steps={every}"]
    args += ["train.val_check_interval=1000", "train.batch_size=2"]
    first = tmp_path / "first"
    ckpts = first / "checkpoints"

    def past_two_intervals() -> bool:
        return any(
            f"step={2 * every}" in p.name or f"step={3 * every}" in p.name for p in ckpts.glob("*.ckpt")
        )

    kill_when(
        [sys.executable, str(ROOT / "train.py"), *args, f"hydra.run.dir={first}"],
        past_two_intervals,
        tmp_path,
    )
    assert not (first / "metrics.json").exists()
    latest = max(int(p.stem.split("step=")[1]) for p in ckpts.glob("epoch=*.ckpt"))
    state = torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=False)  # never half-written
    assert state["global_step"] >= latest - every and state["global_step"] % every == 0
    second = tmp_path / "second"
    run(
        [
            sys.executable,
            str(ROOT / "train.py"),
            *args,
            f"hydra.run.dir={second}",
            f"ckpt_path={ckpts / 'last.ckpt'}",
        ],
        tmp_path,
    )
    assert json.loads((second / "metrics.json").read_text())["global_step"] == steps
    logged = (second / "csv").rglob("metrics.csv")
    first_logged = min(
        int(line.split(",")[header.index("step")])
        for path in logged
        for header in [path.read_text().splitlines()[0].split(",")]
        for line in path.read_text().splitlines()[1:]
        if line.split(",")[header.index("step")]
    )
    assert first_logged >= state["global_step"]  # the step count continues, it does not restart at 0


SLOW_EPISODES = """
import sys, time
from pathlib import Path
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from omnivla.sim.tabletop import TabletopSim
real = TabletopSim.run_episode
def slow(self, *args, **kwargs):
    time.sleep(0.4)
    return real(self, *args, **kwargs)
TabletopSim.run_episode = slow
spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=6, episode_length=8)
ensure_synthetic_dataset(spec, Path(sys.argv[1]))
"""


def test_dataset_generation_killed_then_rerun_equals_an_uninterrupted_run(tmp_path):
    from omnivla.data.synthetic import SyntheticSpec

    spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=6, episode_length=8)
    name = f"synthetic_tabletop_{spec.fingerprint()}"
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    partial = killed / f"{name}.partial"

    def episodes_written() -> bool:
        return partial.is_dir() and any(partial.rglob("*.parquet")) or len(list(partial.rglob("*"))) > 8

    kill_when([sys.executable, "-c", SLOW_EPISODES, str(killed)], episodes_written, tmp_path)
    assert not (killed / name).exists()  # a reader never sees the half-written dataset
    from omnivla.data.synthetic import ensure_synthetic_dataset

    ensure_synthetic_dataset(spec, killed)  # the rerun, and an uninterrupted run beside it
    ensure_synthetic_dataset(spec, clean)
    repo_id = f"omnivla/{name}"
    assert_same_data(columns(killed / name, repo_id), columns(clean / name, repo_id))
    assert not partial.exists()


SLOW_PRECOMPUTE = """
import sys, time
from omnivla.data import precompute as pc
from omnivla.perception.pipeline import SensorPipeline
real = pc.compute_episode
def slow(*args, **kwargs):
    time.sleep(0.5)
    return real(*args, **kwargs)
pc.compute_episode = slow
pipeline = SensorPipeline.from_config(
    {"thermal": {"plugin": "thermal"}}, {"mode": "masked"}, {"plugin": "oracle"}, {"plugin": "static"},
    rgb_key="observation.images.top",
)
pc.precompute(sys.argv[1], sys.argv[2], pipeline, sys.argv[3], videos=False, progress=False)
"""


def test_precompute_killed_then_rerun_equals_an_uninterrupted_run(tmp_path):
    from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset

    spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=6, episode_length=6)
    repo_id, root = ensure_synthetic_dataset(spec, tmp_path / "src")
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    parts = tmp_path / "killed.parts"
    script = [sys.executable, "-c", SLOW_PRECOMPUTE, repo_id, str(root)]
    kill_when([*script, str(killed)], lambda: len(list(parts.glob("*.npz"))) >= 2, tmp_path)
    assert not killed.exists()
    from omnivla.data import precompute as pc
    from tests.data.test_precompute import pipeline

    rerun = pc.precompute(repo_id, root, pipeline(), killed, videos=False, progress=False)
    assert rerun.resumed_episodes >= 2  # the episodes done before the kill are kept
    pc.precompute(repo_id, root, pipeline(), clean, videos=False, progress=False)
    from omnivla.data.precompute import read_manifest

    precomputed_repo = f"{repo_id}_omnivla_{read_manifest(killed)['fingerprint']}"
    killed_cols = columns(killed, precomputed_repo)
    assert_same_data(killed_cols, columns(clean, precomputed_repo))
    assert any(k.startswith("observation.precomputed.") for k in killed_cols)


def test_killed_sweep_job_is_reported_incomplete_and_the_others_still_count(tiny_overrides, tmp_path):
    sweep = tmp_path / "sweep"
    args = [*tiny_overrides, "train.max_steps=400", "train.checkpoint_every_n_steps=1000"]
    args += ["train.val_check_interval=1000", f"hydra.sweep.dir={sweep}"]
    command = [sys.executable, str(ROOT / "train.py"), "-m", "representation=rgb,masked", *args]

    def second_job_training() -> bool:  # the first job finished, the second has begun
        return any((sweep / "0_smolvla-thermal-rgb").glob("metrics.json")) and any(
            (sweep / "1_smolvla-thermal-masked").glob("csv/**/metrics.csv")
        )

    kill_when(command, second_job_training, tmp_path, timeout=400)
    out = run(
        [sys.executable, "-m", "omnivla.eval.report", str(sweep), "-o", str(tmp_path / "report")], tmp_path
    )
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    status = {Path(r["path"]).name: r["status"] for r in report["runs"]}
    assert status == {"0_smolvla-thermal-rgb": "no_eval", "1_smolvla-thermal-masked": "incomplete"}, (
        out.stdout
    )
    text = (tmp_path / "report" / "report.md").read_text()
    assert "incomplete" in text and "1_smolvla-thermal-masked" in text
