"""The paper's protocols as Hydra sweeps: every job composes; a training job evaluates itself; init_from."""

from __future__ import annotations

import itertools
import json
import os
import re
import sys

import pytest
import torch
from omegaconf import OmegaConf
from omegaconf.errors import InterpolationToMissingValueError
from safetensors.torch import load_file, save_file

from omnivla.training.callbacks import export_policy
from omnivla.training.entry import eval_config, run
from omnivla.training.train import build
from tests.conftest import ROOT, compose_config
from tests.helpers import warm

SHIFT_TASK = {"drink": "thermal", "foam": "mmwave", "towel": "acoustic"}
# experiment -> (its sweep, number of jobs)
PROTOCOLS = {
    "table1_representation": ({"sensor": "thermal,mmwave,acoustic", "representation": "rgb,raw,masked"}, 9),
    "table2_backbone": ({"backbone": "smolvla,pi0", "sensor": "thermal,mmwave,acoustic"}, 6),
    "fig6_demos": ({"representation": "raw,masked", "data.episodes_per_task": "10,25,50,100"}, 8),
    "table3_pretrain": ({"representation": "raw,masked"}, 2),
    "table3_adapt": (
        {"data.shift": "drink,foam,towel", "representation": "masked,raw", "adapt.init": "base,pretrained"},
        12,
    ),
}


def jobs(params: dict[str, str]) -> list[list[str]]:
    """The overrides of each job of a sweep, as Hydra's basic sweeper forms them."""
    axes = [[f"{k}={v}" for v in values.split(",")] for k, values in params.items()]
    return [list(job) for job in itertools.product(*axes)]


def test_training_evaluates_nothing_and_starts_from_scratch_by_default(tmp_path):
    cfg = compose_config([], tmp_path)
    assert cfg.eval is None and cfg.init_from is None


@pytest.mark.parametrize("experiment", sorted(PROTOCOLS))
def test_every_job_of_a_protocol_composes_with_its_swept_values(experiment, tmp_path):
    params, n_jobs = PROTOCOLS[experiment]
    cfg = compose_config([f"experiment={experiment}"], tmp_path)
    assert cfg.experiment_name == experiment and cfg.hydra.mode.name == "MULTIRUN"
    assert dict(cfg.hydra.sweeper.params) == params
    expanded = jobs(params)
    assert len(expanded) == n_jobs
    pretrained = ["adapt.pretrained.masked=/pre/masked/policy", "adapt.pretrained.raw=/pre/raw/policy"]
    for job in expanded:
        extra = pretrained if experiment == "table3_adapt" else []
        cfg = compose_config([f"experiment={experiment}", *job, *extra], tmp_path)
        chosen = dict(o.split("=", 1) for o in job)
        for key, value in chosen.items():
            got = (
                cfg.hydra.runtime.choices[key]
                if key in cfg.hydra.runtime.choices
                else OmegaConf.select(cfg, key)
            )
            assert str(got) == value, (key, job)
        tasks = list(cfg.data.tasks)
        ev = OmegaConf.to_container(cfg.eval, resolve=True) if cfg.eval is not None else None
        if experiment in ("table1_representation", "table2_backbone"):
            assert tasks == [chosen["sensor"]] and list(cfg.sensor) == [chosen["sensor"]]
            assert ev["task"] == "auto" and ev["trials"] == 25 and ev["sim"] == "tabletop"
            assert list(eval_config(cfg, tmp_path).task) == [chosen["sensor"]]
            assert cfg.data.episodes_per_task == 100 and cfg.data.val_fraction == 0.0
        elif experiment == "fig6_demos":
            assert tasks == ["thermal"] and list(cfg.sensor) == ["thermal"] and ev["task"] == "thermal"
            assert cfg.run_name.endswith(f"-{chosen['data.episodes_per_task']}ep")
        elif experiment == "table3_pretrain":
            assert cfg.data.kind == "mujoco" and tasks == ["pick_place", "thermal", "mmwave", "acoustic"]
            assert cfg.data.episodes_per_task == 200 and list(cfg.sensor) == ["thermal", "mmwave", "acoustic"]
            assert ev is None  # pretraining only
        else:
            shift, init, representation = chosen["data.shift"], chosen["adapt.init"], chosen["representation"]
            assert cfg.data.kind == "mujoco" and cfg.data.shift == shift and tasks == [SHIFT_TASK[shift]]
            assert cfg.data.episodes_per_task == 25 and list(cfg.sensor) == ["thermal", "mmwave", "acoustic"]
            assert ev["task"] == SHIFT_TASK[shift] and ev["sim"] == "mujoco" and ev["shift"] == shift
            assert cfg.init_from == (f"/pre/{representation}/policy" if init == "pretrained" else None)
            assert cfg.run_name == f"{init}-{representation}-{shift}"


def test_table3_pretrained_init_needs_the_pretraining_run(tmp_path):
    cfg = compose_config(["experiment=table3_adapt", "adapt.init=pretrained", "representation=raw"], tmp_path)
    with pytest.raises(InterpolationToMissingValueError, match="adapt.pretrained.raw"):
        _ = cfg.init_from


def test_eval_config_merges_evaluate_yaml_and_expands_auto_to_the_run_sensors(tmp_path):
    cfg = compose_config(["sensor=all", "eval={trials:2}"], tmp_path)
    ev = eval_config(cfg, tmp_path)
    assert list(ev.task) == ["thermal", "mmwave", "acoustic"] and ev.trials == 2
    assert ev.checkpoint == str(tmp_path / "policy") and ev.seed == 1000 and ev.missing_sensor == "error"
    assert "hydra" not in ev
    rgb = compose_config(["sensor=acoustic", "representation=rgb", "eval={task:auto}"], tmp_path)
    assert list(eval_config(rgb, tmp_path).task) == ["acoustic"]  # VLA-RGB is evaluated on its sensor's task
    typo = compose_config(["eval={trails:2}"], tmp_path)
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['trails'\].*trials"):
        eval_config(typo, tmp_path)


def test_eval_evaluates_the_candidate_count_the_data_was_recorded_with_unless_told_otherwise(tmp_path):
    assert eval_config(compose_config(["eval={trials:2}"], tmp_path), tmp_path).candidates is None
    one = compose_config(["data.candidates=1", "eval={trials:2}"], tmp_path)
    assert eval_config(one, tmp_path).candidates == 1
    told = compose_config(["data.candidates=1", "eval={trials:2,candidates:3}"], tmp_path)
    assert eval_config(told, tmp_path).candidates == 3
    bad = compose_config(["eval={trials:2,candidates:5}"], tmp_path)
    with pytest.raises(ValueError, match=r"eval.candidates must be null .* got 5"):
        eval_config(bad, tmp_path)
    mujoco = compose_config(["data.candidates=1", "eval={trials:2,sim:mujoco}"], tmp_path)
    with pytest.raises(ValueError, match=r"eval.candidates=1 needs sim=tabletop"):
        eval_config(mujoco, tmp_path)  # before training, as evaluate.py would after it


@pytest.mark.parametrize("action_steps", [0, 2.5, "five"])
def test_eval_rejects_a_bad_n_action_steps_before_training(tmp_path, action_steps):
    bad = compose_config([f"eval={{trials:2,n_action_steps:{action_steps}}}"], tmp_path)
    with pytest.raises(ValueError, match=r"eval.n_action_steps must be an integer of at least 1, got"):
        eval_config(bad, tmp_path)
    assert eval_config(compose_config(["eval={n_action_steps:3}"], tmp_path), tmp_path).n_action_steps == 3


@pytest.mark.parametrize("steps", [0, 2.5, "four"])
def test_eval_rejects_a_bad_denoising_step_count_before_training(tmp_path, steps):
    bad = compose_config([f"eval={{trials:2,denoising_steps:{steps}}}"], tmp_path)
    with pytest.raises(ValueError, match=r"eval.denoising_steps must be an integer of at least 1, got"):
        eval_config(bad, tmp_path)
    assert (
        eval_config(compose_config(["eval={denoising_steps:10}"], tmp_path), tmp_path).denoising_steps == 10
    )


def test_a_training_job_with_eval_writes_the_evaluation_into_the_run(tiny_overrides, tmp_path):
    overrides = [*tiny_overrides, "train.max_steps=2", "eval={task:auto,trials:2,max_steps:3,videos:1}"]
    run(compose_config(overrides, tmp_path))
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert list(summary) == ["thermal"] and summary["thermal"]["trials"] == 2
    assert sorted(p.name for p in (tmp_path / "eval" / "trials").iterdir()) == [
        "thermal_000.json",
        "thermal_001.json",
    ]
    assert [p.name for p in (tmp_path / "eval" / "videos").iterdir()] == ["thermal_000.mp4"]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["global_step"] == 2
    assert metrics["eval/thermal/success_rate"] == summary["thermal"]["success_rate"]
    assert metrics["eval/thermal/stage1_rate"] == summary["thermal"]["stage1_rate"]


def test_a_bad_eval_setting_fails_the_job_before_training(tiny_overrides, tmp_path):
    with pytest.raises(ValueError, match="unknown key"):
        run(compose_config([*tiny_overrides, "eval={trails:2}"], tmp_path))
    assert "trails" in (tmp_path / "FAILED.txt").read_text()
    assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "policy").exists()


@pytest.fixture(scope="module")
def pretrained(data_dir, tmp_path_factory):
    """A sensor=all policy folder with weights unlike a fresh build's (as after pretraining)."""
    out = tmp_path_factory.mktemp("pretrained")
    overrides = [f"data.dir={data_dir}", "data.episodes_per_task=2", "data.episode_length=12", "logger=csv"]
    module, _ = build(compose_config([*overrides, "sensor=all"], out))
    generator = torch.Generator().manual_seed(3)
    with torch.no_grad():
        for p in module.policy.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=generator))
    folder = export_policy(module, out / "policy")
    return folder, {k: v.clone() for k, v in module.policy.state_dict().items()}


def test_init_from_reproduces_the_source_policy_weights(pretrained, tiny_overrides, tmp_path):
    folder, source = pretrained
    fresh, _ = build(compose_config([*tiny_overrides, "sensor=all"], tmp_path))
    assert any(not torch.equal(v, source[k]) for k, v in fresh.policy.state_dict().items())
    # Table III's adaptation job: the shifted task's data, the pretrained policy's weights
    job = ["experiment=table3_adapt", "data=synthetic", "adapt.init=pretrained", "representation=masked"]
    cfg = compose_config([*job, *tiny_overrides, f"adapt.pretrained.masked={folder}"], tmp_path)
    assert cfg.init_from == str(folder) and list(cfg.data.tasks) == ["thermal"]
    module, _ = build(cfg)
    state = module.policy.state_dict()
    assert state.keys() == source.keys()
    for key, value in state.items():
        torch.testing.assert_close(value, source[key], rtol=0, atol=0, msg=key)


def test_init_from_refuses_a_folder_that_does_not_fit(pretrained, tiny_overrides, tmp_path):
    folder, _ = pretrained
    with pytest.raises(FileNotFoundError, match=r"init_from: .*nowhere/model\.safetensors not found"):
        build(compose_config([*tiny_overrides, "sensor=all", f"init_from={tmp_path}/nowhere"], tmp_path))
    # a thermal-only run has no mmWave / acoustic projectors for the file's
    with pytest.raises(ValueError, match=r"unexpected \[.*sensor_projectors\.mmwave"):
        build(compose_config([*tiny_overrides, f"init_from={folder}"], tmp_path))
    weights = load_file(str(folder / "model.safetensors"))
    key = next(k for k in weights if ".sensor_projectors.thermal." in k and weights[k].ndim == 2)
    weights[key] = torch.zeros(weights[key].shape[0] + 1, weights[key].shape[1])
    (tmp_path / "bad").mkdir()
    save_file(weights, str(tmp_path / "bad" / "model.safetensors"))
    with pytest.raises(ValueError, match=rf"shapes differ.*{re.escape(key)}"):
        build(compose_config([*tiny_overrides, "sensor=all", f"init_from={tmp_path}/bad"], tmp_path))


def test_a_protocol_sweep_trains_evaluates_and_reports(tiny_overrides, tmp_path):
    """`python train.py -m experiment=table1_representation` (2 of its cells), then the report command."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "offline", "PYTHONPATH": str(ROOT)}
    args = [
        "-m",
        "experiment=table1_representation",
        *tiny_overrides,
        "sensor=acoustic",
        "representation=rgb,masked",
        "train.max_steps=1",
        "eval.trials=2",
        "eval.max_steps=2",
        "eval.videos=0",
        f"hydra.sweep.dir={tmp_path}/sweep",
    ]
    train = warm.run(
        [sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert train.returncode == 0, train.stderr[-4000:]
    jobs_ = sorted(p for p in (tmp_path / "sweep").iterdir() if p.is_dir())
    assert [p.name for p in jobs_] == ["0_smolvla-acoustic-rgb", "1_smolvla-acoustic-masked"]
    summaries = [json.loads((p / "eval" / "summary.json").read_text()) for p in jobs_]
    assert all(list(s) == ["acoustic"] and s["acoustic"]["trials"] == 2 for s in summaries)

    report = warm.run(
        [sys.executable, "-m", "omnivla.eval.report", str(tmp_path / "sweep")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert report.returncode == 0, report.stderr[-4000:]
    text = (tmp_path / "sweep" / "report" / "report.md").read_text()
    assert "## table1_representation" in text and "rows: representation" in text
    for label, s in zip(["VLA-RGB", "OmniVLA"], summaries, strict=True):
        rate, score = s["acoustic"]["success_rate"], s["acoustic"]["task_score"]
        assert f"| {label} | {100 * rate:.0f}% | {100 * rate:.0f}% | {score:.2f} | {score:.2f} |" in text
