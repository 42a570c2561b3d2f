"""Recording through lerobot's Robot/Teleoperator interfaces on the MuJoCo SO-101 with its simulated
sensors: the dataset equals what the simulator's own recorder writes, episodes are re-recorded, stopped and
resumed like lerobot-record's, and a failing device or Ctrl-C keeps every episode saved before it."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from omnivla.data.sources import lerobot_source
from omnivla.hardware.build import make_arm, make_teleop, sensor_rigs
from omnivla.hardware.commands import dataset_spec, record_command
from omnivla.hardware.recording import Recorder, new_events
from omnivla.hardware.streams import SensorStreamError
from tests.conftest import CONF

FRAMES = 10  # per episode: 1 s at 10 fps


def record_cfg(root, *overrides: str):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(
            "record",
            overrides=[
                f"dataset.root={root}",
                "dataset.episode_time_s=1.0",
                *([] if "robot=so101" in overrides else ["robot.image_size=[32,32]"]),
                "keyboard=false",
                *overrides,
            ],
        )


def recorder(cfg, **kwargs) -> Recorder:
    arm = make_arm(cfg.robot, sensor_rigs(cfg.sensor), cfg.drivers, cfg.max_age_s)
    return Recorder(arm, make_teleop(cfg.teleop), dataset_spec(cfg), resume=bool(cfg.resume), **kwargs)


def load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("omnivla/recorded", root=root)


def test_the_recorded_dataset_is_what_the_simulators_own_recorder_writes(tmp_path):
    from omnivla.sensors.rig import build_rig
    from omnivla.sim.mujoco.env import MujocoSim

    root = tmp_path / "demos"
    # every sensor at the control rate; the expert's plan as long as the simulator's below
    report = record_command(record_cfg(root, "robot.sensor_hz={}", "robot.episode_length=12"))
    assert report.episodes == 2 and not root.with_name("demos.partial").exists()
    ds = load(root)
    assert ds.num_episodes == 2 and ds.num_frames == 2 * FRAMES
    assert ds.meta.features["observation.state"]["names"][0] == "shoulder_pan.pos"
    # trained with data=lerobot, state dropout on `position` hides the arm joints and keeps the gripper
    source = lerobot_source(OmegaConf.create({"repo_id": "omnivla/recorded", "root": str(root)}), None)
    assert source.position_dims == (0, 1, 2, 3, 4)
    thermal = build_rig("thermal", {"plugin": "thermal"})
    sim = MujocoSim({"thermal": thermal}, (32, 32), 12, 10)
    for episode, seed in enumerate((0, 1)):  # each reset draws the next placement
        expected = sim.run_episode("thermal", seed).frames[:FRAMES]
        rows = [ds[episode * FRAMES + t] for t in range(FRAMES)]
        for got, want in zip(rows, expected, strict=True):
            np.testing.assert_array_equal(got["action"].numpy(), want["action"])
            np.testing.assert_allclose(got["observation.state"].numpy(), want["observation.state"], atol=1e-4)
            image = (got["observation.images.top"].permute(1, 2, 0).numpy() * 255).round()
            np.testing.assert_array_equal(image, want["observation.images.top"])
        # the alignment rule: each tick holds the latest frame that had arrived, the simulator's frame of
        # some step s <= t (s = t unless the stream thread was still receiving it), and its stamp says which
        stamps = [float(r["streams.thermal"][0]) for r in rows]
        steps = []
        for t, got in enumerate(rows):
            frame = got["observation.sensors.thermal"].numpy()
            match = [
                s for s in range(t + 1) if np.array_equal(frame, expected[s]["observation.sensors.thermal"])
            ]
            assert match, f"episode {episode} tick {t}: not a frame of the simulator's steps 0..{t}"
            steps.append(match[-1])
        assert steps == sorted(steps) and steps[0] == 0
        assert all(
            (a == b) == (sa == sb) for a, b, sa, sb in zip(steps, steps[1:], stamps, stamps[1:], strict=False)
        )
        assert len(set(steps)) >= FRAMES // 2
    timing = np.stack([ds[i]["streams.thermal"].numpy() for i in range(FRAMES)])
    assert np.all((timing[:, 1] >= 0) & (timing[:, 1] < 0.5)) and not timing[:, 2].any()


def test_a_slower_sensor_repeats_its_latest_frame_and_its_age_grows(tmp_path):
    root = tmp_path / "slow"
    record_command(
        record_cfg(
            root,
            "dataset.num_episodes=1",
            "dataset.episode_time_s=1.5",
            "robot.sensor_hz={thermal: 4}",
            "max_age_s=0.2",
        )
    )
    ds = load(root)
    timing = np.stack([ds[i]["streams.thermal"].numpy() for i in range(ds.num_frames)])
    stamps, ages, stale = timing.T
    repeated = np.diff(stamps) == 0
    assert repeated.sum() >= 6  # 4 Hz under a 10 Hz tick: most ticks reuse the latest frame
    frames = np.stack([ds[i]["observation.sensors.thermal"].numpy() for i in range(ds.num_frames)])
    assert all(np.array_equal(frames[i], frames[i + 1]) for i in np.flatnonzero(repeated))
    assert np.all(np.diff(ages)[repeated] > 0)  # the same frame, older at the next tick
    np.testing.assert_array_equal(stale, ages > 0.2)
    assert stale.any()


def test_re_record_and_stop_from_the_keyboard(tmp_path):
    events = new_events()
    episode = {"n": 0}

    def keys(
        tick: int,
    ) -> None:  # left arrow at tick 3 of the first take; Esc at tick 4 of the second episode
        if episode["n"] == 0 and tick == 3:
            events["rerecord_episode"] = events["exit_early"] = True
            episode["n"] = 1
        elif episode["n"] == 1 and tick == FRAMES - 1:
            episode["n"] = 2
        elif episode["n"] == 2 and tick == 4:
            events["stop_recording"] = events["exit_early"] = True

    report = recorder(
        record_cfg(tmp_path / "keys", "dataset.num_episodes=3"), events=events, on_tick=keys
    ).run()
    assert report.rerecorded == 1 and report.episodes == 2 and report.stopped == "stopped from the keyboard"
    lengths = load(tmp_path / "keys").meta.episodes["length"]
    assert list(lengths) == [FRAMES, 5]  # the discarded take left nothing; the stopped episode is kept


def test_resume_adds_episodes_and_keeps_the_earlier_ones(tmp_path):
    root = tmp_path / "resumed"
    record_command(record_cfg(root, "dataset.num_episodes=1"))
    first = load(root)[3]["observation.sensors.thermal"].numpy()
    with pytest.raises(FileExistsError, match="dataset.root: .* exists; resume=true"):
        record_command(record_cfg(root, "dataset.num_episodes=1"))
    record_command(record_cfg(root, "dataset.num_episodes=1", "resume=true", "robot.seed=7"))
    ds = load(root)
    assert ds.num_episodes == 2 and ds.num_frames == 2 * FRAMES
    np.testing.assert_array_equal(ds[3]["observation.sensors.thermal"].numpy(), first)
    with pytest.raises(ValueError, match=r"resume: .* other features .*observation.sensors.mmwave"):
        record_command(record_cfg(root, "dataset.num_episodes=1", "resume=true", "sensor=mmwave"))
    assert load(root).num_episodes == 2 and not root.with_name("resumed.partial").exists()
    with pytest.raises(FileNotFoundError, match="resume=true, but .* holds no dataset"):
        record_command(record_cfg(tmp_path / "none", "resume=true"))


@pytest.mark.parametrize("fault", ["sensor unplugged", "arm unplugged", "ctrl-c"])
def test_a_fault_mid_episode_discards_it_and_keeps_the_episodes_before(tmp_path, fault):
    cfg = record_cfg(tmp_path / fault, "dataset.num_episodes=3")
    starts = []

    def unplug(tick: int) -> None:  # at tick 2 of the second episode
        starts.extend([tick] if tick == 0 else [])
        if len(starts) == 2 and tick == 2:
            if fault == "ctrl-c":
                raise KeyboardInterrupt

            def gone():
                raise OSError("[Errno 19] No such device")

            rec.arm.robot.sources["thermal"].read = gone

    rec = recorder(cfg, on_tick=unplug)
    expected = KeyboardInterrupt if fault == "ctrl-c" else SensorStreamError
    with pytest.raises(
        expected, match="" if fault == "ctrl-c" else r"sensor 'thermal' \(simulated thermal\)"
    ):
        rec.run()
    ds = load(tmp_path / fault)
    assert ds.num_episodes == 1 and ds.num_frames == FRAMES
    assert not (tmp_path / f"{fault}.partial").exists()


def test_an_absent_device_is_named_and_leaves_nothing(tmp_path):
    root = tmp_path / "absent"
    cfg = record_cfg(
        root, "drivers=paper_rig", "drivers.thermal.device=/dev/video99", "sensor.thermal.camera=lepton35"
    )
    from omnivla.drivers.lepton import ThermalCameraError

    with pytest.raises(ThermalCameraError, match="no thermal camera at '/dev/video99'"):
        record_command(cfg)
    assert not root.exists() and not root.with_name("absent.partial").exists()


def test_each_episode_gets_its_task_text(tmp_path):
    tasks = ["pick up the cold can", "put the cold can in the bin"]
    record_command(record_cfg(tmp_path / "tasks", f"dataset.tasks=[{tasks[0]},{tasks[1]}]"))
    ds = load(tmp_path / "tasks")
    assert [ds[0]["task"], ds[FRAMES]["task"]] == tasks


def test_record_configuration_errors_name_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"robot.fps \(5\) must equal dataset.fps \(10\)"):
        record_command(record_cfg(tmp_path / "a", "robot.fps=5"))
    with pytest.raises(ValueError, match=r"robot: Couldn't find a choice class for 'so999_follower'"):
        record_command(record_cfg(tmp_path / "b", "robot.type=so999_follower"))
    with pytest.raises(ValueError, match=r"drivers.thermal: no driver configured"):
        record_command(record_cfg(tmp_path / "c", "~drivers.thermal"))


def test_the_real_arm_is_lerobots_so101_with_the_simulators_features(tmp_path):
    """robot=so101 teleop=so101_leader build lerobot's own classes (no connection); the dataset they would
    record has the simulated arm's state and action names; an arm that is not plugged in is named."""
    from lerobot.robots.so_follower import SO101Follower
    from lerobot.teleoperators.so_leader import SO101Leader

    from omnivla.sim.mujoco import so101

    cfg = record_cfg(
        tmp_path / "real",
        "robot=so101",
        "teleop=so101_leader",
        "drivers=paper_rig",
        "sensor.thermal.camera=lepton35",
        "robot.port=/dev/ttyACM9",
        f"+robot.calibration_dir={tmp_path}",
        f"+teleop.calibration_dir={tmp_path}",
    )
    rec = recorder(cfg)
    assert isinstance(rec.arm.robot, SO101Follower) and isinstance(rec.teleop, SO101Leader)
    features = rec.arm.features()
    assert features["observation.state"]["names"] == features["action"]["names"] == so101.FEATURE_NAMES
    assert features["observation.images.top"]["shape"] == (480, 640, 3)
    assert features["observation.sensors.thermal"]["shape"] == (120, 160)  # the Lepton 3.5's raster
    assert features["streams.thermal"]["names"] == ["timestamp_s", "age_s", "stale"]
    with pytest.raises(ConnectionError, match="/dev/ttyACM"):
        rec.run()
    assert not (tmp_path / "real").exists() and not (tmp_path / "real.partial").exists()
