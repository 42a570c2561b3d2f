"""The CI learning test: the main job's recipe, trained here, must do its task at new placements.

It trains `python train.py`'s default (preset=tiny, thermal, sensor-masked images, 100 demonstrations, a fixed
seed) for 1200 of its 1500 steps, to shorten the CI run (its target: 10 minutes), and evaluates 50 held-out
placements in closed loop. The bar is what no policy without the thermal image can reach: a policy that sees
only RGB picks the right can by chance (1 / number of cans). It fails when the sensor images stop reaching the
policy, when the masks are wrong, or when actions are denormalised wrongly (README, "Results").
About 5 to 6 minutes in the suite, on one of its two workers.
"""

from __future__ import annotations

import json

import numpy as np

from omnivla.training.entry import run
from tests.conftest import compose_config

#: the recipe's schedule (its warm-up, then the cosine decay to the last step) over 1200 steps: training seeds
#: 0, 1 and 2 completed 74%, 64% and 100% of these trials (one thread; seed 0's stage 1 94%); with the
#: expert's key/values frozen (backbone.policy.train_last_vlm_kv=false) 94%, 100% and 96%, and re-planning
#: every 5 steps as well 78%, 90% and 90% (1000 steps left seed 2 at 0%)
STEPS = 1200
TRIALS = 50
EVAL_SEED = 1000  # evaluate.py's default: training placements use seeds below 1000


def chance_of_right_object(task: str, seeds: range) -> float:
    """Mean over the trials of 1 / number of candidates: the right-object rate of a policy that cannot tell
    them apart (VLA-RGB), counted from the simulator's scenes."""
    from omnivla.sim.tabletop import GRIPPABLE, TabletopSim

    sim = TabletopSim({})
    counts = [sum(o.name == GRIPPABLE[task] for o in sim.start(task, seed).objects) for seed in seeds]
    return float(np.mean([1 / n for n in counts]))


def test_the_main_job_learns_the_thermal_task_well_above_chance(data_dir, tmp_path):
    cfg = compose_config(
        [
            "preset=tiny",
            f"data.dir={data_dir}",
            "logger=csv",
            f"train.max_steps={STEPS}",
            f"eval={{task: auto, trials: {TRIALS}, seed: {EVAL_SEED}, videos: 0}}",
        ],
        tmp_path,
    )
    assert (
        cfg.seed == 0
        and cfg.train.max_steps == STEPS
        and list(cfg.sensor) == ["thermal"]
        and cfg.representation.mode == "masked"
    )
    run(cfg)  # what train.py runs: training, then the closed-loop evaluation of the exported policy
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    chance = chance_of_right_object("thermal", range(EVAL_SEED, EVAL_SEED + TRIALS))
    assert 0.3 < chance < 0.6  # two or three cans per scene
    right_object = metrics["eval/thermal/stage1_rate"]
    success = metrics["eval/thermal/success_rate"]
    # 50 trials at chance give a right-object rate above chance + 0.3 with probability < 0.01%
    assert right_object >= chance + 0.3, (right_object, chance, metrics)
    assert success >= 0.6, (success, chance, metrics)
