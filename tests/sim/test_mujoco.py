"""MuJoCo SO-101 benchmark: IK, hidden state only in the sensors, experts, sensor physics, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from omnivla.eval.metrics import TrialResult
from omnivla.perception.segmenter import OBJECT_LABELS_KEY
from omnivla.registry import SENSORS
from omnivla.sim.mujoco import so101
from omnivla.sim.mujoco.env import CAMERAS, MujocoSim, camera_key
from omnivla.sim.mujoco.scenes import SHIFTS, make_layout

HW = (48, 48)
SENSOR_TASKS = ("thermal", "mmwave", "acoustic")


@pytest.fixture(scope="module")
def sensors():
    return {n: SENSORS.build(n) for n in SENSOR_TASKS}


@pytest.fixture(scope="module")
def sim(sensors):
    return MujocoSim(sensors, image_size=HW, episode_length=30, cameras=CAMERAS)


def _run_expert(live) -> None:
    for action in live.expert:
        live.command(action)


def _trial_json(live, task: str) -> dict:
    """The outcome as evaluate.py writes it (trials/<task>_<i>.json): it must serialise, so plain bools."""
    result = TrialResult(task, 0, 0, live.right_object, live.success, live.manipulation_done)
    return json.loads(json.dumps(result.to_json()))


def test_ik_reaches_points_pointing_down(sim) -> None:
    live = sim.start("thermal", 0)
    rng = np.random.default_rng(0)
    try:
        for _ in range(20):
            r, ang, z = rng.uniform(0.13, 0.2), rng.uniform(-1.0, 1.0), rng.uniform(0.01, 0.12)
            target = np.array([0.0, -0.24, 0.0]) + [r * np.sin(ang), r * np.cos(ang), z]
            q0 = np.array([-ang, 0.5, 1.4, 1.2, 0.0])
            q, err = live.ik.solve(target, q0)
            pos, mat = live.ik.forward(q)
            assert err < 1e-3 and np.linalg.norm(pos - target) < 1e-3
            assert mat[:, 2] @ [0, 0, -1] > 0.999  # the jaws point straight down
            assert np.all(q >= live.ik.low - 1e-9) and np.all(q <= live.ik.high + 1e-9)
    finally:
        live.close()


def test_actions_round_trip_and_bounds() -> None:
    arm = np.array([0.1, -0.2, 1.3, 0.9, -0.4])
    back, opening = so101.from_action(so101.to_action(arm, 0.25))
    assert np.allclose(back, arm, atol=1e-5) and opening == pytest.approx(0.25)
    low, high = so101.action_bounds()
    assert low.shape == high.shape == (6,) and (low < high).all() and high[5] == 100.0


@pytest.mark.parametrize("task", SENSOR_TASKS)
def test_hidden_state_reaches_only_its_sensor(sim, sensors, task) -> None:
    """Same placement, hidden state on another candidate, same commands: every camera byte-identical."""
    a, b = sim.start(task, 4), sim.start(task, 4, swap_hidden=True)
    try:
        assert a.layout.target != b.layout.target
        commands = a.expert  # both episodes are driven by the same command sequence
        for t, action in enumerate(commands):  # every frame of the episode
            fa, fb = a.frame(), b.frame()
            for camera in CAMERAS:
                assert np.array_equal(fa[camera_key(camera)], fb[camera_key(camera)]), (camera, t)
            assert np.array_equal(fa[OBJECT_LABELS_KEY], fb[OBJECT_LABELS_KEY]), t
            key = sensors[task].raw_key
            assert not np.array_equal(fa[key], fb[key]), f"the {task} sensor must see the hidden state ({t})"
            a.command(action)
            b.command(action)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("task", (*SENSOR_TASKS, "pick_place"))
def test_expert_succeeds_and_stages(sim, task) -> None:
    wins = 0
    for seed in range(6):
        live = sim.start(task, seed)
        try:
            _run_expert(live)
            wins += live.success
            assert live.right_object  # the expert grasps the target first
            assert _trial_json(live, task)["success"] is True
        finally:
            live.close()
    assert wins == 6


@pytest.mark.parametrize("task", SENSOR_TASKS)
def test_wrong_candidate_is_stage_one_failure_with_the_manipulation_done(sim, task) -> None:
    """The expert's motion on a non-target candidate (a can into the bin, a lid opened, a cloth pulled) is
    neither the right object nor a success, but its manipulation is done: what VLA-RGB can at best reach."""
    live = sim.start(task, 2)
    try:
        wrong = next(o for o in live.layout.grippable if o.label != live.layout.target)
        live.layout.target, real = wrong.label, live.layout.target
        from omnivla.sim.mujoco.expert import plan

        commands = plan(live.layout, live.ik, 30)  # the expert's plan for the wrong candidate
        live.layout.target = real
        for action in commands:
            live.command(action)
        assert live.manipulated and live.manipulated[0] is wrong
        assert not live.right_object and not live.success
        assert live.manipulation_done
        outcome = _trial_json(live, task)
        assert (outcome["right_object"], outcome["success"], outcome["manipulation"]) == (False, False, True)
    finally:
        live.close()


def test_grasping_without_finishing_is_no_manipulation(sim) -> None:
    live = sim.start("thermal", 2)
    try:
        from omnivla.sim.mujoco.expert import plan

        commands = plan(live.layout, live.ik, 30)
        for action in commands[: len(commands) // 2]:  # grasped and lifted, not yet in the bin
            live.command(action)
        assert live.right_object and not live.manipulation_done and not live.success
    finally:
        live.close()


def test_closing_in_the_air_grasps_nothing(sim) -> None:
    live = sim.start("mmwave", 1)
    try:
        home = so101.to_action(so101.HOME_RAD, 1.0)
        live.command(home)
        live.command(so101.to_action(so101.HOME_RAD, 0.0))
        assert live.attached is None and not live.manipulated
        assert all(live.lid_angle(o) < 0.05 for o in live.layout.grippable)
    finally:
        live.close()


def test_lid_follows_the_gripper_open(sim) -> None:
    live = sim.start("mmwave", 3)
    try:
        _run_expert(live)
        target = next(o for o in live.layout.grippable if o.label == live.layout.target)
        assert live.lid_angle(target) > 1.0
        assert all(live.lid_angle(o) < 0.05 for o in live.layout.grippable if o is not target)
    finally:
        live.close()


@pytest.mark.parametrize("task", SENSOR_TASKS)
def test_sensor_marks_the_target_in_the_top_camera(sim, sensors, task) -> None:
    """With the plugins' default calibration the sensor singles out the target's pixels in the top view."""
    s = sensors[task]
    for seed in range(3):
        live = sim.start(task, seed)
        try:
            frame = live.frame()
            lab = frame[OBJECT_LABELS_KEY]
            aligned = s.calibrate(s.preprocess(s.from_storage(frame[s.raw_key])), HW)
            target = live.layout.target
            others = [k for k in np.unique(lab) if k not in (0, target)]
            assert others and (lab == target).any()
            if task == "thermal":  # the cold can is the coldest candidate
                assert np.nanmean(aligned[lab == target]) < min(np.nanmean(aligned[lab == k]) for k in others)
            else:  # the hidden item / ringing phone is where the map peaks
                assert np.nanmax(aligned[lab == target]) > max(np.nanmax(aligned[lab == k]) for k in others)
        finally:
            live.close()


def test_thermal_sees_the_warm_servos(sim, sensors) -> None:
    live = sim.start("acoustic", 0)  # no temperatures in this task's objects: only the arm is warm
    try:
        s = sensors["thermal"]
        celsius = s.preprocess(s.from_storage(live.frame()[s.raw_key])).values
        assert np.nanmax(celsius) > 27.0 and np.nanmedian(celsius) == pytest.approx(24.0, abs=1.0)
    finally:
        live.close()


@pytest.mark.parametrize("shift", SHIFTS)
def test_shifts_change_the_scene(sensors, shift) -> None:
    task = {"drink": "thermal", "foam": "mmwave", "towel": "acoustic"}[shift]
    plain, shifted = make_layout(task, 5), make_layout(task, 5, shift)
    assert [o.kind for o in plain.objects] != [o.kind for o in shifted.objects] or (
        [o.radar_material for o in plain.objects] != [o.radar_material for o in shifted.objects]
    )
    sim = MujocoSim(sensors, image_size=HW, episode_length=30, shift=shift)
    base = MujocoSim(sensors, image_size=HW, episode_length=30)
    a, b = sim.start(task, 5), base.start(task, 5)
    try:
        assert not np.array_equal(a.frame()[camera_key("top")], b.frame()[camera_key("top")])
        _run_expert(a)
        assert a.success
    finally:
        a.close()
        b.close()
    if shift == "drink":
        assert "bottle" in shifted.instruction
    if shift == "towel":
        assert "towel" in shifted.instruction


def test_deterministic_by_seed(sim) -> None:
    a, b = sim.start("acoustic", 9), sim.start("acoustic", 9)
    try:
        for action in a.expert[:10]:
            a.command(action)
            b.command(action)
        fa, fb = a.frame(), b.frame()
        assert all(np.array_equal(fa[k], fb[k]) for k in fa)
    finally:
        a.close()
        b.close()


def test_bad_input_is_named(sensors) -> None:
    with pytest.raises(ValueError, match="unknown task 'juggle'"):
        make_layout("juggle", 0)
    with pytest.raises(ValueError, match="unknown shift 'plush'"):
        make_layout("thermal", 0, "plush")
    with pytest.raises(ValueError, match="cameras: unknown"):
        MujocoSim(sensors, cameras=("side",))
    with pytest.raises(ValueError, match="episode_length"):
        MujocoSim(sensors, episode_length=3)
    with pytest.raises(ValueError, match="unknown task 'juggle'"):
        MujocoSim(sensors).start("juggle", 0)
