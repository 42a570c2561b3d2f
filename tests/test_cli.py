"""`python train.py` as a user runs it: single run, multirun with a crashing job, DDP on two CPU processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from tests.conftest import ROOT, compose_config
from tests.helpers import warm


def run_train(
    args: list[str], cwd: Path, timeout: int = 600, cold: bool = False
) -> subprocess.CompletedProcess:
    """``python train.py <args>``; ``cold``: a whole new interpreter, every import done anew (else forked
    from the warm one, tests/helpers/warm.py)."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "offline", "PYTHONPATH": str(ROOT)}
    return (subprocess.run if cold else warm.run)(
        [sys.executable, str(ROOT / "train.py"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_train_py_runs_and_logs_to_wandb_offline_and_csv(tiny_overrides, tmp_path):
    overrides = [o for o in tiny_overrides if o != "logger=csv"]
    out = run_train(
        [*overrides, "train.max_steps=3", "train.log_every_n_steps=1", f"hydra.run.dir={tmp_path}/run"],
        cwd=tmp_path,
        cold=True,  # train.py as a user starts it, in an interpreter that has imported nothing yet
    )
    assert out.returncode == 0, out.stderr[-4000:]
    run = tmp_path / "run"
    assert json.loads((run / "metrics.json").read_text())["global_step"] == 3
    assert (run / "policy" / "model.safetensors").exists()
    assert (run / "checkpoints" / "last.ckpt").exists()
    (wandb_run,) = (run / "wandb").glob("offline-run-*")  # one offline wandb run, with the pictures
    media = sorted(p.name.split("_")[0] for p in (wandb_run / "files" / "media" / "images").glob("*.png"))
    assert media == ["loss", "preview"]
    assert "train/loss" in (run / "csv" / "metrics.csv").read_text().splitlines()[0]
    preview = cv2.imread(str(run / "preview.png"))
    assert preview is not None and preview.shape[1] > 2 * 64  # thermal + RGB columns
    assert cv2.imread(str(run / "loss.png")) is not None


def test_multirun_gives_one_folder_per_job_and_survives_a_crashing_job(tiny_overrides, tmp_path):
    out = run_train(
        [
            "-m",
            *[o for o in tiny_overrides if o != "logger=csv"],  # wandb (offline) on: one run per job
            "train.max_steps=1",
            "representation=rgb,raw,masked",
            f"hydra.sweep.dir={tmp_path}/sweep",
        ],
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    jobs = sorted(p for p in (tmp_path / "sweep").iterdir() if p.is_dir() and p.name[0].isdigit())
    assert [p.name for p in jobs] == [
        "0_smolvla-thermal-rgb",
        "1_smolvla-thermal-raw",
        "2_smolvla-thermal-masked",
    ]
    assert all((p / "metrics.json").exists() and (p / "policy" / "config.json").exists() for p in jobs)
    assert all(len(list((p / "wandb").glob("offline-run-*"))) == 1 for p in jobs)

    crash = run_train(
        [
            "-m",
            *tiny_overrides,
            "train.max_steps=1",
            "segmenter.plugin=no_such_segmenter,oracle",
            f"hydra.sweep.dir={tmp_path}/crash",
        ],
        cwd=tmp_path,
    )
    failed, ok = sorted(p for p in (tmp_path / "crash").iterdir() if p.is_dir() and p.name[0].isdigit())
    assert "no_such_segmenter" in (failed / "FAILED.txt").read_text()
    assert (ok / "metrics.json").exists(), crash.stderr[-4000:]


def test_train_py_under_ddp_trains_two_ranks_on_different_data_to_identical_weights(tiny_overrides, tmp_path):
    """`python train.py trainer=ddp_cpu`: two gloo ranks (Lightning re-runs the command for rank 1), each
    dumping its weights and the frames it trained on (tests/helpers/ddp_probe.py's callback)."""
    import torch

    from omnivla.training.train import build

    args = [*tiny_overrides, "train.max_steps=3", "train.batch_size=2"]
    dump = f"+callbacks.dump_rank={{_target_: tests.helpers.ddp_probe.DumpRank, out: '{tmp_path}'}}"
    out = run_train([*args, "trainer=ddp_cpu", dump, f"hydra.run.dir={tmp_path}/ddp"], cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-4000:]
    assert "distributed_backend=gloo" in out.stderr + out.stdout
    assert json.loads((tmp_path / "ddp" / "metrics.json").read_text())["global_step"] == 3
    assert (tmp_path / "ddp" / "policy" / "model.safetensors").exists()
    seen = [set(json.loads((tmp_path / f"rank{r}.json").read_text())) for r in (0, 1)]
    assert seen[0] and seen[1] and not seen[0] & seen[1]  # each rank its own shard of the data
    first, second = (torch.load(tmp_path / f"rank{r}.pt") for r in (0, 1))
    initial = build(compose_config(args, tmp_path / "fresh"))[0].policy.state_dict()
    assert [k for k in first if not torch.equal(first[k], initial[k])]  # it trained
    for key, value in first.items():
        torch.testing.assert_close(second[key], value, rtol=0, atol=0, msg=key)  # gradients all-reduced


def test_only_rank_zero_writes_the_run_files(tiny_overrides, tmp_path, monkeypatch):
    from lightning.pytorch.utilities.rank_zero import rank_zero_only

    from omnivla.training import entry
    from omnivla.training import train as train_module

    cfg = compose_config([*tiny_overrides, f"hydra.run.dir={tmp_path}"], tmp_path)
    monkeypatch.setattr(rank_zero_only, "rank", 1)
    monkeypatch.setattr(train_module, "train", lambda cfg, out: {"global_step": 1})
    entry.run(cfg)
    assert not (tmp_path / "metrics.json").exists()

    def fail(cfg, out):
        raise RuntimeError("rank 1 broke")

    monkeypatch.setattr(train_module, "train", fail)
    with pytest.raises(RuntimeError):
        entry.run(cfg)
    assert not (tmp_path / "FAILED.txt").exists()
    monkeypatch.setattr(rank_zero_only, "rank", 0)
    with pytest.raises(RuntimeError):
        entry.run(cfg)
    assert "rank 1 broke" in (tmp_path / "FAILED.txt").read_text()


def test_paper_preset_without_hub_fails_fast_and_says_what_to_do(tiny_overrides, tmp_path):
    import time

    start = time.monotonic()
    out = run_train(
        [*tiny_overrides, "preset=paper", f"hydra.run.dir={tmp_path}/paper"], cwd=tmp_path, timeout=120
    )
    elapsed = time.monotonic() - start
    assert out.returncode != 0
    assert "lerobot/smolvla_base" in out.stderr and "--local-dir" in out.stderr
    assert elapsed < 60  # interpreter + imports; the hub check itself is immediate offline
    assert "PretrainedUnavailableError" in (tmp_path / "paper" / "FAILED.txt").read_text()


CONFIG_ONLY = """
import runpy, sys
sys.argv = [sys.argv[1], *sys.argv[2:]]
try:
    runpy.run_path(sys.argv[0], run_name="__main__")
except SystemExit as exc:
    assert not exc.code, exc.code
heavy = sorted(m for m in ("torch", "lightning", "lerobot", "transformers") if m in sys.modules)
print("imported:", heavy, file=sys.stderr)
assert not heavy, heavy
"""


@pytest.mark.parametrize("script", ["train.py", "evaluate.py", "record.py", "deploy.py"])
@pytest.mark.parametrize("flag", ["--cfg=job", "--help"])
def test_printing_the_config_or_the_help_imports_no_deep_learning_library(script, flag):
    """`python train.py --cfg job` answers in a fraction of a second: torch and lerobot load in the job."""
    out = subprocess.run(  # a new interpreter: a warm one has torch imported already
        [sys.executable, "-c", CONFIG_ONLY, str(ROOT / script), flag],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip(), "nothing printed"
