"""The report command: paper-style tables from fabricated run folders (exact numbers), plots, listings."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import cv2
import pytest
from omegaconf import OmegaConf

from omnivla.eval.report import NoRunsError, find_runs, write_report
from tests.conftest import ROOT
from tests.helpers import warm

# The paper's Table I: (success rate, task score) per task.
TABLE_I = {
    "rgb": {"thermal": (0.28, 0.62), "mmwave": (0.08, 0.34), "acoustic": (0.40, 0.70)},
    "raw": {"thermal": (0.52, 0.74), "mmwave": (0.68, 0.84), "acoustic": (0.48, 0.62)},
    "masked": {"thermal": (0.80, 0.91), "mmwave": (0.84, 0.88), "acoustic": (0.88, 0.92)},
}


def metrics(
    success: float, score: float, stage1: float | None = None, trials: int = 25, manipulation: float = 1.0
) -> dict:
    return {
        "trials": trials,
        "success_rate": success,
        "task_score": score,
        "stage1_rate": stage1 if stage1 is not None else 2 * score - success,
        "stage2_rate": success,
        "manipulation_rate": manipulation,
        "mean_steps": 20.0,
    }


def make_run(
    root: Path,
    name: str,
    experiment: str,
    overrides: list[str],
    summary: dict | None = None,
    failed: str | None = None,
    trained: bool = True,
    choices: dict | None = None,
    sensors: list[str] | None = None,
) -> Path:
    """A run folder as `python train.py -m` leaves it (.hydra files, metrics.json, eval/summary.json)."""
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    config = {
        "experiment_name": experiment,
        "seed": 0,
        "train": {"max_steps": 300},
        "backbone": {"plugin": "x"},
    }
    if sensors:
        config["sensor"] = {name: {"plugin": name} for name in sensors}
    OmegaConf.save(OmegaConf.create(config), run / ".hydra" / "config.yaml")
    OmegaConf.save(OmegaConf.create(overrides), run / ".hydra" / "overrides.yaml")
    all_choices = {"backbone": "smolvla", "preset": "tiny", "hydra/launcher": "basic"} | (choices or {})
    OmegaConf.save(
        OmegaConf.create({"hydra": {"runtime": {"choices": all_choices}}}), run / ".hydra" / "hydra.yaml"
    )
    if trained:
        (run / "metrics.json").write_text(json.dumps({"train/loss": 0.5, "global_step": 300}))
    if summary is not None:
        (run / "eval").mkdir()
        (run / "eval" / "summary.json").write_text(json.dumps(summary))
    if failed is not None:
        (run / "FAILED.txt").write_text(f"Traceback (most recent call last):\n  File x\n{failed}\n")
    return run


@pytest.fixture
def table1_runs(tmp_path) -> Path:
    root = tmp_path / "multirun" / "2026-01-01" / "10-00-00"
    job = 0
    for sensor in ("thermal", "mmwave", "acoustic"):
        for representation in ("rgb", "raw", "masked"):
            success, score = TABLE_I[representation][sensor]
            make_run(
                root,
                f"{job}_smolvla-{sensor}-{representation}",
                "table1_representation",
                [f"sensor={sensor}", f"representation={representation}", "experiment=table1_representation"],
                summary={sensor: metrics(success, score)},
                choices={"sensor": sensor, "representation": representation},
            )
            job += 1
    make_run(
        root,
        "9_smolvla-thermal-rgb",
        "table1_representation",
        ["sensor=thermal", "representation=rgb", "experiment=table1_representation", "seed=1"],
        failed="RuntimeError: CUDA out of memory",
    )
    make_run(
        root, "10_smolvla-acoustic-raw", "table1_representation", ["sensor=acoustic", "representation=raw"]
    )
    make_run(root, "11_smolvla-mmwave-raw", "table1_representation", ["sensor=mmwave"], trained=False)
    return root


def test_table_i_is_laid_out_like_the_paper_and_failed_runs_are_listed(table1_runs, tmp_path):
    report_md = write_report(table1_runs.parents[1], tmp_path / "report")
    text = report_md.read_text()
    header = (
        "| representation | Thermal SR | mmWave SR | Acoustic SR | Average SR | Thermal score | mmWave score "
        "| Acoustic score | Average score |"
    )
    rows = [
        "| VLA-RGB | 28% | 8% | 40% | 25% | 0.62 | 0.34 | 0.70 | 0.55 |",
        "| VLA-RAW | 52% | 68% | 48% | 56% | 0.74 | 0.84 | 0.62 | 0.73 |",
        "| OmniVLA | 80% | 84% | 88% | 84% | 0.91 | 0.88 | 0.92 | 0.90 |",
    ]
    lines = text.splitlines()
    start = lines.index(header)
    assert lines[start + 2 : start + 5] == rows  # paper row order, below the separator
    assert "trials per task: 25" in text and "fixed: backbone=smolvla, preset=tiny" in text
    paper = text.index("The paper's numbers (Table I)")  # beside ours, after our table
    assert start < paper and "| OmniVLA | 80% | 84% | 88% | 84% | 0.91 | 0.88 | 0.92 | 0.90 |" in text[paper:]
    assert "## Failed runs" in text and "9_smolvla-thermal-rgb`: RuntimeError: CUDA out of memory" in text
    assert "10_smolvla-acoustic-raw` (metrics.json, no eval/summary.json)" in text
    assert "11_smolvla-mmwave-raw` (no metrics.json" in text

    report = json.loads((tmp_path / "report" / "report.json").read_text())
    table = report["experiments"]["table1_representation"]
    assert table["tasks"] == ["thermal", "mmwave", "acoustic"] and table["row_keys"] == ["representation"]
    omnivla = table["rows"][2]
    assert omnivla["label"] == "OmniVLA" and omnivla["cells"]["mmwave"]["success_rate"] == pytest.approx(0.84)
    assert omnivla["average"]["task_score"] == pytest.approx((0.91 + 0.88 + 0.92) / 3)
    assert table["counts"] == {"ok": 9, "failed": 1, "no_eval": 1, "incomplete": 1}
    bars = cv2.imread(str(tmp_path / "report" / "table1_representation_success.png"))
    assert bars is not None and (bars < 200).any()  # drawn, not blank
    assert "![table1_representation](table1_representation_success.png)" in text


def test_table_iii_stage_rates_per_method(tmp_path):
    paper = {  # (init, representation): {task: (stage 1, stage 2)}
        ("base", "masked"): {"thermal": (1.00, 0.24), "mmwave": (0.56, 0.40), "acoustic": (0.76, 0.16)},
        ("pretrained", "raw"): {"thermal": (0.76, 0.84), "mmwave": (0.52, 0.76), "acoustic": (0.60, 0.92)},
        ("pretrained", "masked"): {"thermal": (1.00, 0.92), "mmwave": (0.92, 0.80), "acoustic": (0.92, 0.92)},
    }
    shifts = {"thermal": "drink", "mmwave": "foam", "acoustic": "towel"}
    job = 0
    for (init, representation), tasks in paper.items():
        for task, (stage1, stage2) in tasks.items():
            overrides = [
                f"data.shift={shifts[task]}",
                f"representation={representation}",
                f"adapt.init={init}",
            ]
            overrides += ["adapt.pretrained.masked=/runs/a/policy", "adapt.pretrained.raw=/runs/b/policy"]
            summary = {task: metrics(stage2, 0.5 * (stage1 + stage2), stage1, manipulation=0.96)}
            make_run(tmp_path / "adapt", f"{job}_{init}-{representation}", "table3_adapt", overrides, summary)
            job += 1
    text = write_report(tmp_path / "adapt").read_text()
    assert (
        "| adapt.init / representation | Thermal stage 1 | Thermal stage 2 | Thermal manipulation "
        "| mmWave stage 1 | mmWave stage 2 | mmWave manipulation | Acoustic stage 1 | Acoustic stage 2 "
        "| Acoustic manipulation |"
    ) in text
    lines = text.splitlines()
    stage_rows = [
        ln for ln in lines if ln.startswith(("| OmniVLA-Base", "| Pretrained")) and "stage" not in ln
    ]
    assert stage_rows[-3:] == [
        "| OmniVLA-Base | 100% | 24% | 96% | 56% | 40% | 96% | 76% | 16% | 96% |",
        "| Pretrained VLA-RAW | 76% | 84% | 96% | 52% | 76% | 96% | 60% | 92% | 96% |",
        "| Pretrained OmniVLA | 100% | 92% | 96% | 92% | 80% | 96% | 92% | 92% | 96% |",
    ]
    assert "The paper's numbers (Table III, stage 1 / stage 2)" in text
    assert "| Pretrained OmniVLA | 92% | 80% | 92% | 88% |" in text  # success rates, average 88%
    assert (tmp_path / "adapt" / "report" / "table3_adapt_success.png").exists()


def test_fig6_numeric_sweep_sorts_numerically_averages_seeds_and_plots_success_vs_demos(tmp_path):
    points = {"raw": {5: [0.2], 25: [0.4], 100: [0.6]}, "masked": {5: [0.4], 25: [0.6, 0.8], 100: [0.9]}}
    job = 0
    for representation, by_demos in points.items():
        for demos, rates in by_demos.items():
            for seed, rate in enumerate(rates):
                overrides = [
                    f"representation={representation}",
                    f"data.episodes_per_task={demos}",
                    f"seed={seed}",
                ]
                summary = {"thermal": metrics(rate, rate)}
                make_run(tmp_path / "fig6", f"{job}_x", "fig6_demos", overrides, summary)
                job += 1
    out = tmp_path / "out"
    text = write_report(tmp_path / "fig6", out).read_text()
    labels = [
        ln.split(" | ")[0]
        for ln in text.splitlines()
        if ln.startswith("| VLA-RAW,") or ln.startswith("| OmniVLA,")
    ]
    assert labels[:6] == [f"| {m}, {d} demos" for m in ("VLA-RAW", "OmniVLA") for d in (5, 25, 100)]
    assert "| OmniVLA, 25 demos | 70% | 70% | 0.70 | 0.70 |" in text  # two seeds averaged
    report = json.loads((out / "report.json").read_text())
    table = report["experiments"]["fig6_demos"]
    assert table["x_key"] == "data.episodes_per_task" and table["row_keys"][-1] == "data.episodes_per_task"
    assert (
        table["rows"][4]["cells"]["thermal"]["runs"] == 2
        and table["rows"][4]["cells"]["thermal"]["trials"] == 50
    )
    plot = cv2.imread(str(out / "fig6_demos_success_vs_episodes_per_task.png"))
    assert plot is not None and plot.shape[0] > 100
    assert report["plots"]["fig6_demos"] == [
        "fig6_demos_success.png",
        "fig6_demos_success_vs_episodes_per_task.png",
    ]


def test_a_folder_without_runs_is_a_clear_error(tmp_path):
    (tmp_path / "empty" / "eval" / "2026").mkdir(parents=True)
    with pytest.raises(NoRunsError, match=r"no training runs under .*empty.*\.hydra/config\.yaml"):
        find_runs(tmp_path / "empty")
    with pytest.raises(NoRunsError, match="not a folder"):
        find_runs(tmp_path / "missing")
    out = warm.run(
        [sys.executable, "-m", "omnivla.eval.report", str(tmp_path / "empty")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1 and "no training runs" in out.stderr and "Traceback" not in out.stderr


def test_cli_writes_the_report_where_asked(table1_runs, tmp_path):
    out = warm.run(
        [sys.executable, "-m", "omnivla.eval.report", str(table1_runs), "-o", str(tmp_path / "rep")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "| OmniVLA | 80% | 84% | 88% | 84% |" in out.stdout
    assert {p.name for p in (tmp_path / "rep").iterdir()} == {
        "report.md",
        "report.json",
        "table1_representation_success.png",
    }


def test_the_report_logs_its_plots_to_a_wandb_run(table1_runs, tmp_path):
    out = warm.run(
        [
            sys.executable,
            "-m",
            "omnivla.eval.report",
            str(table1_runs),
            "-o",
            str(tmp_path / "rep"),
            "--wandb",
            "offline",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "WANDB_MODE": "offline"},
    )
    assert out.returncode == 0, out.stderr[-3000:]
    (run,) = (tmp_path / "rep" / "wandb").glob("offline-run-*")
    images = [p.relative_to(run / "files" / "media" / "images") for p in run.rglob("*.png")]
    assert [p.parent.name for p in images] == ["report"] and images[0].name.startswith(
        "table1_representation"
    )


def test_a_failed_or_unfinished_cell_is_shown_in_the_table_not_dropped(tmp_path):
    root = tmp_path / "multirun"
    for job, (sensor, status) in enumerate(
        [("thermal", "ok"), ("mmwave", "failed"), ("acoustic", "running")]
    ):
        make_run(
            root,
            f"{job}_smolvla-{sensor}-masked",
            "table1_representation",
            [f"sensor={sensor}", "representation=masked"],
            summary={sensor: metrics(0.8, 0.9)} if status == "ok" else None,
            failed="FloatingPointError: non-finite training loss nan at step 12"
            if status == "failed"
            else None,
            trained=status != "running",
            choices={"sensor": sensor, "representation": "masked"},
            sensors=[sensor],
        )
    text = write_report(root).read_text()
    assert "| all runs | 80% | failed | incomplete | – | 0.90 | failed | incomplete | – |" in text
