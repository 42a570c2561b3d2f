"""bench/learning.py as documented: trains and evaluates each representation, prints one JSON line."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, TINY_DATA
from tests.helpers import warm


def run_bench(args: list[str], cwd: Path) -> tuple[subprocess.CompletedProcess, dict]:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "offline", "PYTHONPATH": str(ROOT)}
    command = [sys.executable, str(ROOT / "bench" / "learning.py"), *args]
    done = warm.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done, json.loads(done.stdout.strip().splitlines()[-1])


def test_learning_bench_trains_evaluates_and_reports_each_representation(tmp_path):
    done, summary = run_bench(
        [
            "--task=thermal",
            "--episodes=2",
            "--steps=2",
            "--trials=2",
            "--representations",
            "rgb",
            "masked",
            f"--data-dir={tmp_path / 'data'}",
            f"--out={tmp_path / 'runs'}",
            "--",
            "preset=smoke",
            *TINY_DATA[1:],  # the episode length; the bench sets the number of episodes
            "data.sensors=[thermal]",
            "train.batch_size=2",
            "eval.max_steps=3",
        ],
        tmp_path,
    )
    assert summary["task"] == "thermal" and summary["status"] == {"rgb": "ok", "masked": "ok"}
    for rep in ("rgb", "masked"):
        assert 0.0 <= summary["success"][rep] <= 1.0 and 0.0 <= summary["manipulation"][rep] <= 1.0
        assert set(summary["first_chunk_cm"][rep]) == {"train", "heldout"}
        for landing in summary["first_chunk_cm"][rep].values():
            assert set(landing) == {"expert", "nearest", "spread"} and min(landing.values()) >= 0
        metrics = json.loads((tmp_path / "runs" / rep / "metrics.json").read_text())
        assert metrics["eval/thermal/success_rate"] == summary["success"][rep]
    assert "rgb: success" in done.stdout and "masked: success" in done.stdout and summary["seconds"] > 0


def test_first_chunk_landing_tells_a_choice_among_candidates_from_their_average():
    """Two candidates 20 cm apart: chunks that end on one or the other are 0 cm from the nearest candidate
    and spread 10 cm about their mean; chunks that end at the midpoint are 10 cm from both, spread 0."""
    import numpy as np

    spec = importlib.util.spec_from_file_location("bench_learning", ROOT / "bench" / "learning.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    candidates = np.array([[-0.1, 0.05], [0.1, 0.05]])
    choosing = np.array([[-0.1, 0.05], [0.1, 0.05], [-0.1, 0.05], [0.1, 0.05]])
    to_expert, to_nearest, spread = bench.landing_cm(choosing, candidates, np.array([0.1, 0.05]))
    np.testing.assert_allclose(to_nearest, 0, atol=1e-9)
    np.testing.assert_allclose(to_expert, [20, 0, 20, 0])
    assert spread == pytest.approx(10)
    averaging = np.array([[0.0, 0.05]] * 4)
    _, to_nearest, spread = bench.landing_cm(averaging, candidates, np.array([0.1, 0.05]))
    np.testing.assert_allclose(to_nearest, 10)
    assert spread == pytest.approx(0, abs=1e-9)


def test_a_failing_job_is_reported_as_failed_not_dropped(tmp_path):
    args = ["--representations", "masked", f"--out={tmp_path / 'runs'}", "--", "backbone=no_such_backbone"]
    done, summary = run_bench(args, tmp_path)
    assert summary["status"] == {"masked": "failed"} and summary["success"] == {"masked": None}
    assert "FAILED" in done.stdout
