"""The real-time loop: the next chunk is computed while the current one executes, actions are clipped, and a
stale stream, a non-finite action or a streak of missed deadlines stops the arm where it is."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from omnivla.deploy import ControlLoop, SafetyLimits, SimulatedRobot, summary

LIMITS = SafetyLimits(low=np.full(2, -1.0), high=np.full(2, 1.0), max_step=np.full(2, 0.1))


class FakePolicy:
    """Chunks of ``value`` computed in ``seconds``; keeps when each computation ran."""

    def __init__(self, value=0.05, seconds=0.0, chunk=6) -> None:
        self.value, self.seconds, self.chunk = value, seconds, chunk
        self.busy: list[tuple[float, float]] = []
        self.threads: set[str] = set()

    def reset(self):
        pass

    def predict_action_chunk(self, observation):
        start = time.monotonic()
        self.threads.add(threading.current_thread().name)
        time.sleep(self.seconds)
        self.busy.append((start, time.monotonic()))
        return np.full((self.chunk, 2), self.value, dtype=np.float32)


class FakeRobot:
    def __init__(self, stale_after: int | None = None, send_s: float = 0.0) -> None:
        self.sent: list[tuple[float, np.ndarray]] = []
        self.reads, self.stale_after, self.send_s = 0, stale_after, send_s

    def get_observation(self):
        self.reads += 1
        stale = self.stale_after is not None and self.reads > self.stale_after
        return {"timestamps": {"observation.sensors.thermal": time.monotonic() - (5.0 if stale else 0.0)}}

    def send_action(self, action):
        time.sleep(self.send_s)
        self.sent.append((time.monotonic(), np.asarray(action).copy()))


def test_actions_are_clipped_to_the_limits_and_the_step_per_tick():
    np.testing.assert_allclose(LIMITS.apply(np.array([3.0, -3.0]), None), [1.0, -1.0])
    np.testing.assert_allclose(LIMITS.apply(np.array([0.5, -0.5]), np.array([0.0, 0.0])), [0.1, -0.1])


def test_the_next_chunk_is_computed_while_the_current_one_executes():
    policy, robot = FakePolicy(seconds=0.12), FakeRobot()
    report = ControlLoop(policy, robot, LIMITS, rate_hz=20).run("t", ticks=24)
    assert report.ticks == 24 and report.stopped is None and report.chunks >= 4
    assert len(policy.threads) > 1  # the first chunk on the control thread, the next ones beside it
    sends = [t for t, _ in robot.sent]
    background = policy.busy[1:]
    assert any(start < t < end for start, end in background for t in sends)  # the arm moved meanwhile
    np.testing.assert_allclose(robot.sent[0][1], [0.05, 0.05])


@pytest.mark.parametrize(
    ("policy", "robot", "reason"),
    [
        (FakePolicy(), FakeRobot(stale_after=4), "stream 'observation.sensors.thermal' is stale"),
        (FakePolicy(value=np.nan), FakeRobot(), "non-finite action"),
        (FakePolicy(), FakeRobot(send_s=0.08), "3 deadlines missed in a row"),
    ],
)
def test_a_fault_stops_the_loop_and_holds_the_arm(policy, robot, reason):
    report = ControlLoop(policy, robot, LIMITS, rate_hz=20, max_missed=3).run("t", ticks=30)
    assert report.stopped is not None and report.stopped.startswith(reason), report.stopped
    assert report.ticks < 30
    if robot.sent:  # the last command is repeated: the arm holds where it is
        np.testing.assert_array_equal(robot.sent[-1][1], robot.sent[-2][1] if len(robot.sent) > 1 else 0)


def test_the_loop_drives_the_simulated_robot_with_an_omnivla_checkpoint(data_dir, tmp_path):
    from omnivla.inference import OmniVLAPolicy
    from omnivla.registry import SENSORS
    from omnivla.sim.tabletop import TabletopSim
    from omnivla.training.callbacks import export_policy
    from omnivla.training.train import build
    from tests.conftest import TINY_DATA, compose_config

    module, _ = build(compose_config([f"data.dir={data_dir}", *TINY_DATA, "logger=csv"], tmp_path))
    policy = OmniVLAPolicy.from_pretrained(export_policy(module, tmp_path / "policy"))
    sim = TabletopSim({n: SENSORS.build(n) for n in ("thermal", "mmwave", "acoustic")})
    low, high = sim.action_bounds()
    limits = SafetyLimits(low, high, max_step=np.array([0.05, 0.05, 0.05, 1.0]))
    robot = SimulatedRobot(sim, "thermal", seed=4)
    report = ControlLoop(policy, robot, limits, rate_hz=15).run("pick up the cold can", ticks=12)
    assert report.ticks == 12 and report.stopped is None and len(robot.sent) == 12
    steps = np.diff(np.stack(robot.sent), axis=0)
    assert np.all(np.abs(steps) <= limits.max_step + 1e-6)
    stats = summary(report, 15)
    assert {"Calibrate", "Segment", "ComposeMasked", "policy"} <= set(stats["stages"])
