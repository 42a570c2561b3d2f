"""Synthetic tabletop: RGB carries no hidden state, determinism, expert success, calibrated peaks on masks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.scene import Scene
from omnivla.sim.tabletop import LABELS_KEY, RGB_KEY, TASKS, TabletopSim

HW = (64, 64)


@pytest.fixture(scope="module")
def sensors():
    return {n: SENSORS.build(n) for n in ("thermal", "mmwave", "acoustic")}


@pytest.fixture(scope="module")
def sim(sensors):
    return TabletopSim(sensors, image_size=HW, episode_length=30, fps=10)


def _aligned(sensor, frame) -> np.ndarray:
    return sensor.calibrate(sensor.preprocess(sensor.from_storage(frame[sensor.raw_key])), HW)


@pytest.mark.parametrize("task", TASKS)
def test_swap_hidden_keeps_rgb_and_changes_sensor(sim, sensors, task) -> None:
    a, b = sim.run_episode(task, 7), sim.run_episode(task, 7, swap_hidden=True)
    assert a.target != b.target
    assert np.array_equal(a.frames[0][RGB_KEY], b.frames[0][RGB_KEY])  # before the expert moves
    assert np.array_equal(a.frames[0][LABELS_KEY], b.frames[0][LABELS_KEY])
    key = sensors[task].raw_key
    assert not np.array_equal(a.frames[0][key], b.frames[0][key])


def _swap_hidden_state(scene: Scene) -> Scene:
    """Give the hidden property to another candidate without touching anything the camera sees."""
    objs = list(scene.objects)
    if scene.task == "thermal":
        cans = [i for i, o in enumerate(objs) if o.name == "can"]
        temps = [objs[i].temperature_c for i in cans]
        for i, t in zip(cans, temps[1:] + temps[:1], strict=True):
            objs[i] = replace(objs[i], temperature_c=t)
    else:
        hidden = next(i for i, o in enumerate(objs) if o.rgb is None)
        other = next(
            o for o in objs if o.label > 0 and np.hypot(o.x - objs[hidden].x, o.y - objs[hidden].y) > 0.08
        )
        objs[hidden] = replace(objs[hidden], x=other.x, y=other.y)
    return replace(scene, objects=tuple(objs))


@pytest.mark.parametrize("task", TASKS)
def test_rgb_and_masks_never_depend_on_hidden_state(sim, sensors, task) -> None:
    ep = sim.run_episode(task, 3)
    for t in (0, 10, 20, 29):
        swapped = _swap_hidden_state(ep.scenes[t])
        assert np.array_equal(sim.render_rgb(swapped), ep.frames[t][RGB_KEY])
        assert np.array_equal(sim.render_labels(swapped), ep.frames[t][LABELS_KEY])
    s = sensors[task]
    assert not np.array_equal(s.simulate(_swap_hidden_state(ep.scenes[0])), s.simulate(ep.scenes[0]))


@pytest.mark.parametrize("task", TASKS)
def test_candidates_look_identical(sim, task) -> None:
    frame = sim.run_episode(task, 11).frames[0]
    rgb, lab = frame[RGB_KEY], frame[LABELS_KEY]
    colours = [np.sort(rgb[lab == k].reshape(-1, 3), axis=0).mean(axis=0) for k in range(1, lab.max() + 1)]
    for c in colours[1:]:
        assert np.abs(c - colours[0]).max() < 6.0  # same object drawn at different sub-pixel offsets


def test_deterministic_by_seed(sim) -> None:
    for task in TASKS:
        a, b = sim.run_episode(task, 5), sim.run_episode(task, 5)
        assert a.target == b.target and a.task == b.task
        for fa, fb in zip(a.frames, b.frames, strict=True):
            assert fa.keys() == fb.keys() and all(np.array_equal(fa[k], fb[k]) for k in fa)
        c = sim.run_episode(task, 6)
        assert not np.array_equal(a.frames[0][RGB_KEY], c.frames[0][RGB_KEY])


@pytest.mark.parametrize("task", TASKS)
def test_expert_succeeds_and_actions_are_next_states(sim, sensors, task) -> None:
    for seed in range(4):
        ep = sim.run_episode(task, seed)
        assert ep.success and 1 <= ep.target <= 3 and len(ep.frames) == 30
        states = np.stack([f["observation.state"] for f in ep.frames])
        actions = np.stack([f["action"] for f in ep.frames])
        assert states.dtype == np.float32 and states.shape == (30, 4)
        assert np.array_equal(actions[:-1], states[1:])
        f = ep.frames[0]
        assert f[RGB_KEY].dtype == np.uint8 and f[RGB_KEY].shape == (*HW, 3)
        assert f[LABELS_KEY].dtype == np.uint8 and set(np.unique(f[LABELS_KEY])) >= {0, ep.target}
        for s in sensors.values():
            assert f[s.raw_key].shape == s.raw_spec().shape and f[s.raw_key].dtype == np.float32
    assert "cold can" in sim.run_episode("thermal", 0).task


@pytest.mark.parametrize("task", TASKS)
def test_calibrated_target_peak_overlaps_its_mask(sim, sensors, task) -> None:
    sensor = sensors[task]
    for seed in range(8):
        ep = sim.run_episode(task, seed)
        frame = ep.frames[0]
        aligned = _aligned(sensor, frame)
        # thermal: the target is the cold can (minimum); radar/audio: the strongest return/sound
        idx = np.nanargmin(aligned) if task == "thermal" else np.nanargmax(aligned)
        r, c = np.unravel_index(idx, aligned.shape)
        lab = frame[LABELS_KEY]
        near = lab[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2]
        assert (near == ep.target).any(), (task, seed, ep.target, lab[r, c])


def test_every_sensor_sees_every_task(sim, sensors) -> None:
    ep = sim.run_episode("mmwave", 2)
    aligned = _aligned(sensors["thermal"], ep.frames[0])  # boxes at ambient: no cold/warm spot
    assert np.nanmax(aligned) - np.nanmin(aligned) < 2.0
    assert np.isfinite(
        sensors["acoustic"]
        .preprocess(sensors["acoustic"].from_storage(ep.frames[0][sensors["acoustic"].raw_key]))
        .values
    ).all()


def test_unknown_task_lists_tasks(sim) -> None:
    with pytest.raises(ValueError, match="thermal, mmwave, acoustic"):
        sim.run_episode("olfactory", 0)


@pytest.mark.parametrize("task", TASKS)
def test_a_fixed_candidate_count_sets_every_scene_and_leaves_its_other_draws_alone(sensors, task) -> None:
    from omnivla.sim.tabletop import GRIPPABLE

    def count(s: TabletopSim, seed: int) -> int:
        return sum(o.name == GRIPPABLE[task] for o in s.start(task, seed).objects)

    seeds = range(30)
    benchmark = TabletopSim(sensors, image_size=HW)
    drawn = [count(benchmark, seed) for seed in seeds]
    assert set(drawn) == {2, 3}  # the benchmark: 2 or 3 identical candidates per scene (module docstring)
    for fixed in (1, 2, 3):
        sim = TabletopSim(sensors, image_size=HW, candidates=fixed)
        assert [count(sim, seed) for seed in seeds] == [fixed] * len(seeds)
        for seed in (s for s, n in zip(seeds, drawn, strict=True) if n == fixed):
            assert sim.start(task, seed).objects == benchmark.start(task, seed).objects
    one = TabletopSim(sensors, image_size=HW, candidates=1)
    assert all(one.run_episode(task, seed).success for seed in range(5))  # the expert still does the task


@pytest.mark.parametrize("bad", [0, 4, 1.5, True, "2"])
def test_a_candidate_count_outside_1_to_3_is_refused_by_name(sensors, bad) -> None:
    with pytest.raises(ValueError, match=r"candidates must be null .* from 1 to 3, got"):
        TabletopSim(sensors, image_size=HW, candidates=bad)
