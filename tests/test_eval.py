"""Closed-loop evaluation: the runtime loop, the paper's metrics, bad policies, and evaluate.py end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from omnivla.eval.metrics import TrialResult, markdown_table, summarize
from omnivla.eval.rollout import ExpertActor, run_trial
from omnivla.registry import SENSORS
from omnivla.sim.tabletop import TASKS, TabletopSim
from omnivla.training.callbacks import export_policy
from omnivla.training.train import build
from tests.conftest import ROOT, TINY_DATA, compose_config
from tests.helpers.sampling import count_sampling


@pytest.fixture(scope="module")
def sim():
    return TabletopSim({name: SENSORS.build(name) for name in TASKS}, image_size=(64, 64), episode_length=40)


def test_task_score_is_half_right_object_half_manipulation():
    trials = [
        TrialResult("thermal", 0, 10, right_object=True, success=True),
        TrialResult("thermal", 1, 40, right_object=True, success=False, failure="timeout after 40 steps"),
        TrialResult("thermal", 2, 40, right_object=False, success=False, failure="timeout after 40 steps"),
        TrialResult("mmwave", 0, 12, right_object=True, success=True),
    ]
    summary = summarize(trials)
    assert summary["thermal"]["success_rate"] == pytest.approx(1 / 3)
    assert summary["thermal"]["task_score"] == pytest.approx((1.0 + 0.5 + 0.0) / 3)
    assert summary["thermal"]["stage1_rate"] == pytest.approx(2 / 3)
    assert summary["thermal"]["timeouts"] == 2
    assert summary["all"]["trials"] == 4 and summary["all"]["success_rate"] == pytest.approx(0.5)
    assert "| thermal | 3 | 33% | 0.50 |" in markdown_table(summary)


@pytest.mark.parametrize("task", TASKS)
def test_the_expert_through_the_runtime_loop_succeeds(task, sim):
    results = [run_trial(ExpertActor(sim), sim, task, seed, max_steps=40) for seed in range(4)]
    assert all(r.success and r.right_object and r.failure is None for r in results), results
    assert all(r.clipped_actions == 0 for r in results)


class SwappedExpert(ExpertActor):
    """The expert's motion for the scene with the hidden state moved to another candidate: the right motion
    on the wrong object, as a policy that cannot see the hidden state would do at best."""

    def start_episode(self, task: str, seed: int) -> None:
        self._traj = self.sim.expert_trajectory(task, seed, swap_hidden=True)


@pytest.mark.parametrize("task", TASKS)
def test_the_motion_on_the_wrong_candidate_counts_as_manipulation_not_success(task, sim):
    results = [run_trial(SwappedExpert(sim), sim, task, seed, max_steps=40) for seed in range(4)]
    assert all(r.manipulation and not r.right_object and not r.success for r in results), results
    right = [run_trial(ExpertActor(sim), sim, task, seed, max_steps=40) for seed in range(4)]
    assert all(r.manipulation and r.success for r in right)
    summary = summarize(results)[task]
    assert summary["manipulation_rate"] == 1.0 and summary["stage1_rate"] == 0.0


class Constant:
    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def reset(self):
        pass

    def select_action(self, observation):
        return self.action


def test_nonfinite_actions_fail_the_trial_and_evaluation_goes_on(sim):
    bad = run_trial(Constant([np.nan, 0, 0, 1]), sim, "thermal", 0, max_steps=10)
    assert not bad.success and bad.nonfinite_actions == 1 and "non-finite" in bad.failure and bad.steps == 0
    good = run_trial(ExpertActor(sim), sim, "thermal", 0, max_steps=40)
    assert good.success


def test_out_of_range_actions_are_clipped_and_counted_and_a_stuck_policy_times_out(sim):
    far = run_trial(Constant([5.0, -5.0, 9.0, 3.0]), sim, "mmwave", 0, max_steps=6)
    assert far.clipped_actions == 6 and not far.success and not far.manipulation
    assert far.failure == "timeout after 6 steps" and not far.right_object


class NumpyFlags:
    """An episode whose outcome flags are numpy bools (as MuJoCo's acoustic ones once were)."""

    def __init__(self, live) -> None:
        self.live = live

    def __getattr__(self, name: str):
        value = getattr(self.live, name)
        return np.bool_(value) if name in ("success", "right_object", "manipulation_done") else value


class NumpyFlagsSim:
    def __init__(self, sim) -> None:
        self.sim = sim

    def __getattr__(self, name: str):
        return getattr(self.sim, name)

    def start(self, task: str, seed: int) -> NumpyFlags:
        return NumpyFlags(self.sim.start(task, seed))


def test_a_trial_with_numpy_outcome_flags_is_written_as_json(sim):
    result = run_trial(ExpertActor(sim), NumpyFlagsSim(sim), "thermal", 0, max_steps=40)
    written = json.loads(json.dumps(result.to_json()))  # what evaluate.py writes for every trial
    assert (written["success"], written["right_object"], written["manipulation"]) == (True, True, True)


@pytest.fixture(scope="module")
def checkpoint(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("evalrun")
    overrides = [f"data.dir={data_dir}", *TINY_DATA, "train.batch_size=2", "logger=csv"]
    module, _ = build(compose_config(overrides, out))
    return export_policy(module, out / "policy")


def eval_cfg(checkpoint, **kw):
    base = {
        "checkpoint": str(checkpoint),
        "task": "thermal",
        "trials": 2,
        "seed": 1000,
        "max_steps": 5,
        "fps": 10,
        "videos": 1,
        "device": None,
        "missing_sensor": "error",
    }
    return OmegaConf.create(base | kw)


def test_evaluate_writes_trials_summary_and_videos(checkpoint, tmp_path):
    from omnivla.eval.evaluate import evaluate

    summary = evaluate(eval_cfg(checkpoint), tmp_path)
    assert summary["thermal"]["trials"] == 2
    trials = sorted((tmp_path / "trials").glob("*.json"))
    assert [p.name for p in trials] == ["thermal_000.json", "thermal_001.json"]
    assert json.loads(trials[0].read_text())["seed"] == 1000
    assert "| thermal | 2 |" in (tmp_path / "summary.md").read_text()
    video = cv2.VideoCapture(str(tmp_path / "videos" / "thermal_000.mp4"))
    ok, frame = video.read()
    assert ok and frame.shape[1] == 2 * frame.shape[0]  # RGB | the thermal sensor-masked image
    assert not (tmp_path / "videos" / "thermal_001.mp4").exists()


def test_evaluate_refuses_unknown_tasks_and_a_checkpoint_without_the_tasks_sensor(checkpoint, tmp_path):
    from omnivla.eval.evaluate import evaluate

    with pytest.raises(ValueError, match="unknown task.*kitchen.*thermal, mmwave, acoustic"):
        evaluate(eval_cfg(checkpoint, task="kitchen"), tmp_path)
    with pytest.raises(ValueError, match=r"'mmwave' sensor.*\['thermal'\]"):
        evaluate(eval_cfg(checkpoint, task="mmwave"), tmp_path)


def test_evaluate_fixes_the_candidate_count_on_the_tabletop_only(checkpoint, tmp_path, monkeypatch):
    from omnivla.eval import evaluate as module

    built = []
    monkeypatch.setattr(module, "TabletopSim", lambda *a, **kw: built.append(kw) or TabletopSim(*a, **kw))
    summary = module.evaluate(eval_cfg(checkpoint, candidates=1, trials=1, videos=0), tmp_path / "one")
    assert summary["thermal"]["trials"] == 1 and [kw["candidates"] for kw in built] == [1]
    with pytest.raises(ValueError, match="candidates=1 needs sim=tabletop"):
        module.evaluate(eval_cfg(checkpoint, candidates=1, sim="mujoco"), tmp_path / "mujoco")
    with pytest.raises(ValueError, match=r"candidates must be null .* got 0"):
        module.evaluate(eval_cfg(checkpoint, candidates=0), tmp_path / "zero")


def test_evaluate_py_runs_from_the_command_line(checkpoint, tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "evaluate.py"),
            f"checkpoint={checkpoint}",
            "trials=1",
            "max_steps=3",
            "videos=0",
            f"hydra.run.dir={tmp_path}/eval",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env={**__import__("os").environ, "HF_HUB_OFFLINE": "1", "PYTHONPATH": str(ROOT)},
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads((tmp_path / "eval" / "summary.json").read_text())["thermal"]["trials"] == 1


def test_evaluate_refreshes_prompts_in_the_background_then_stops(checkpoint, tmp_path, monkeypatch):
    """prompt_refresh_s: the rollouts' phrases come from a background thread that evaluation shuts down."""
    from omnivla.eval import evaluate as ev
    from omnivla.inference import OmniVLAPolicy

    wrappers, threads = [], []
    real_load = OmniVLAPolicy.from_pretrained

    def spy(*args, **kwargs):
        policy = real_load(*args, **kwargs)
        wrappers.append(policy.pipeline.prompter)
        real_start = policy.pipeline.prompter.refresher.start

        def start(task, rgb=None):
            real_start(task, rgb)
            threads.append(policy.pipeline.prompter.refresher._thread)

        policy.pipeline.prompter.refresher.start = start
        return policy

    monkeypatch.setattr(OmniVLAPolicy, "from_pretrained", spy)
    summary = ev.evaluate(eval_cfg(checkpoint, prompt_refresh_s=0.01), tmp_path)
    assert summary["thermal"]["trials"] == 2
    (wrapper,) = wrappers
    assert type(wrapper).__name__ == "RefreshingPrompter"
    assert threads and all(not t.is_alive() for t in threads)  # started during rollouts, stopped at the end
    assert wrapper.refresher._thread is None


def test_evaluate_segments_at_a_lower_rate_than_control(checkpoint, tmp_path, monkeypatch):
    """segment_every=3: the checkpoint's segmenter runs on every third control step of a rollout."""
    from omnivla.eval import evaluate as ev
    from omnivla.registry import SEGMENTERS
    from omnivla_plugins.segmenters.periodic import PeriodicSegmenter

    calls = {"outer": 0, "inner": 0}
    outer, inner_cls = PeriodicSegmenter.segment, type(SEGMENTERS.build("oracle"))
    inner = inner_cls.segment

    def count(key, fn):
        def wrapped(self, *args, **kwargs):
            calls[key] += 1
            return fn(self, *args, **kwargs)

        return wrapped

    monkeypatch.setattr(PeriodicSegmenter, "segment", count("outer", outer))
    monkeypatch.setattr(inner_cls, "segment", count("inner", inner))
    ev.evaluate(eval_cfg(checkpoint, trials=1, max_steps=6, videos=0, segment_every=3), tmp_path)
    assert calls["outer"] >= 6 and calls["inner"] == -(-calls["outer"] // 3)


@pytest.mark.parametrize("action_steps", [1, 3, 5])
def test_evaluate_runs_n_action_steps_of_each_chunk(checkpoint, tmp_path, monkeypatch, action_steps):
    """n_action_steps=k: a rollout predicts a new chunk every k control steps, whatever the checkpoint set."""
    from omnivla.eval import evaluate as ev

    chunks, _ = count_sampling(monkeypatch)
    cfg = eval_cfg(checkpoint, trials=1, max_steps=8, videos=0, n_action_steps=action_steps)
    ev.evaluate(cfg, tmp_path)
    steps = json.loads((tmp_path / "trials" / "thermal_000.json").read_text())["steps"]
    assert steps == 8 and len(chunks) == -(-steps // action_steps)


@pytest.mark.parametrize("action_steps", [0, "chunk+1", 2.5])
def test_evaluate_rejects_n_action_steps_outside_the_chunk(checkpoint, tmp_path, action_steps):
    from omnivla.eval import evaluate as ev

    chunk = json.loads((checkpoint / "config.json").read_text())["chunk_size"]
    action_steps = chunk + 1 if action_steps == "chunk+1" else action_steps
    with pytest.raises(ValueError, match=f"n_action_steps must be an integer from 1 to .* {chunk}"):
        ev.evaluate(eval_cfg(checkpoint, n_action_steps=action_steps), tmp_path)


def test_evaluate_draws_each_chunk_in_denoising_steps_expert_passes(checkpoint, tmp_path, monkeypatch):
    """denoising_steps=N reaches the policy evaluate.py loads: N expert passes per predicted chunk."""
    from omnivla.eval import evaluate as ev

    chunks, passes = count_sampling(monkeypatch)
    ev.evaluate(
        eval_cfg(checkpoint, trials=1, max_steps=4, videos=0, n_action_steps=2, denoising_steps=3), tmp_path
    )
    assert len(chunks) == 2 and len(passes) == 3 * 2
    with pytest.raises(ValueError, match=r"denoising_steps must be an integer of at least 1, got 0"):
        ev.evaluate(eval_cfg(checkpoint, denoising_steps=0), tmp_path)


def test_checkpoint_given_from_home_evaluates_the_rig_it_recorded(checkpoint, tmp_path, monkeypatch):
    from lerobot.configs.policies import PreTrainedConfig

    from omnivla.eval.evaluate import evaluate

    recorded = PreTrainedConfig.from_pretrained(str(checkpoint)).omnivla_pipeline["sim_rigs"]
    assert recorded["thermal"]["plugin"] == "thermal" and "vmin" not in recorded["thermal"]
    monkeypatch.setenv("HOME", str(checkpoint.parent.parent))
    home_path = f"~/{checkpoint.parent.name}/{checkpoint.name}"
    summary = evaluate(eval_cfg(home_path, trials=1, videos=0), tmp_path)
    assert summary["thermal"]["trials"] == 1


def test_evaluation_is_reproducible_whatever_the_random_state_before_it(checkpoint, tmp_path, monkeypatch):
    """The flow-matching noise is seeded per trial: a rerun (or the evaluation after training) scores the
    same, action for action."""
    import torch

    from omnivla.eval.evaluate import evaluate
    from omnivla.inference import OmniVLAPolicy

    actions: list[np.ndarray] = []
    select = OmniVLAPolicy.select_action
    monkeypatch.setattr(
        OmniVLAPolicy, "select_action", lambda self, obs: actions.append(select(self, obs)) or actions[-1]
    )
    runs = []
    for state in (1, 2):
        torch.manual_seed(state)
        actions.clear()
        evaluate(eval_cfg(checkpoint, videos=0), tmp_path / str(state))
        runs.append(np.stack(actions))
    np.testing.assert_array_equal(runs[0], runs[1])
