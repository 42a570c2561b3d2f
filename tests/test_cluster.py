"""Sweeps beyond one process: jobs as separate processes through hydra-submitit-launcher (as on SLURM), the
SLURM launcher config, and an Optuna search that optimises a metric train.py returns."""

from __future__ import annotations

import json
import os
import sys

import pytest
import yaml

from omnivla.training.entry import optimized
from tests.conftest import ROOT, compose_config
from tests.helpers import warm
from tests.test_cli import run_train

EVAL = ["eval={task: auto, trials: 1, max_steps: 5, videos: 0}"]


def test_submitit_local_runs_each_job_as_its_own_process_and_the_report_reads_the_sweep(
    tiny_overrides, tmp_path
):
    sweep = tmp_path / "sweep"
    overrides = [o for o in tiny_overrides if o != "logger=csv"]  # wandb (offline): one run per job
    out = run_train(
        [
            "-m",
            "hydra/launcher=submitit_local",
            *overrides,
            "train.max_steps=2",
            *EVAL,
            "representation=rgb,masked",
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and p.name[0].isdigit())
    assert [p.name for p in jobs] == ["0_smolvla-thermal-rgb", "1_smolvla-thermal-masked"]
    for job in jobs:
        metrics = json.loads((job / "metrics.json").read_text())
        assert metrics["global_step"] == 2 and "eval/thermal/success_rate" in metrics
        assert len(list((job / "wandb").glob("offline-run-*"))) == 1
    processes = [p for p in (sweep / ".submitit").iterdir() if list(p.glob("*_result.pkl"))]
    assert len(processes) == 2  # submitit's local executor: one process (its pid names the folder) per job
    report = warm.run(
        [sys.executable, "-m", "omnivla.eval.report", str(sweep)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert report.returncode == 0, report.stderr[-3000:]
    table = (sweep / "report" / "report.md").read_text()
    assert "2 runs — 2 evaluated, 0 failed" in table and "| VLA-RGB |" in table and "| OmniVLA |" in table


def test_optuna_search_maximises_the_optimized_metric(tiny_overrides, tmp_path):
    sweep = tmp_path / "search"
    out = run_train(
        [
            "-m",
            "hparams_search=tabletop_optuna",
            "hydra.sweeper.n_trials=2",
            "hydra.sweeper.sampler.n_startup_trials=2",
            "train.max_steps=choice(1,2)",
            "eval.trials=1",
            "eval.max_steps=5",
            *tiny_overrides,
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    result = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    assert set(result["best_params"]) == {"backbone.policy.optimizer_lr", "train.max_steps"}
    values = [
        json.loads((job / "metrics.json").read_text())["eval/thermal/success_rate"]
        for job in sweep.iterdir()
        if job.is_dir() and job.name[0].isdigit()
    ]
    assert len(values) == 2 and result["best_value"] == max(values)


def test_the_slurm_launcher_config_asks_one_gpu_per_job(tmp_path):
    cfg = compose_config(["hydra/launcher=slurm", "hydra.launcher.partition=gpu"], tmp_path)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert (launcher.partition, launcher.gpus_per_node, launcher.tasks_per_node) == ("gpu", 1, 1)
    assert launcher.timeout_min > 0 and launcher.array_parallelism >= 12


def test_an_optimized_metric_the_run_lacks_is_named():
    assert optimized({"train/loss": 0.5}, None) == 0.5
    assert optimized({"eval/thermal/success_rate": 0.4}, "eval/thermal/success_rate") == 0.4
    with pytest.raises(KeyError, match="eval/thermal/success_rat'.*train/loss"):
        optimized({"train/loss": 0.5}, "eval/thermal/success_rat")
