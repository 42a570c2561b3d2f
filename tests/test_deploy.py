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
    def __init__(self, stale_after: int | None = None, send_s: float = 0.0, fail_after: int | None = None):
        self.sent: list[tuple[float, np.ndarray]] = []
        self.reads, self.stale_after, self.send_s, self.fail_after = 0, stale_after, send_s, fail_after

    def get_observation(self):
        self.reads += 1
        if self.fail_after is not None and self.reads > self.fail_after:
            raise OSError("sensor 'thermal' (lepton /dev/video0) failed: unplugged")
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
        (FakePolicy(), FakeRobot(fail_after=5), "observation failed: sensor 'thermal' (lepton /dev/video0)"),
    ],
)
def test_a_fault_stops_the_loop_and_holds_the_arm(policy, robot, reason):
    report = ControlLoop(policy, robot, LIMITS, rate_hz=20, max_missed=3).run("t", ticks=30)
    assert report.stopped is not None and report.stopped.startswith(reason), report.stopped
    assert report.ticks < 30
    if robot.sent:  # the last command is repeated: the arm holds where it is
        np.testing.assert_array_equal(robot.sent[-1][1], robot.sent[-2][1] if len(robot.sent) > 1 else 0)


class CountingPolicy:
    """Call n returns the chunk 100 n + [0, 1, ..., 7] (normalised: a tenth of it), computed in ``seconds``;
    keeps the real-time-chunking arguments it was given."""

    def __init__(self, rtc: bool, seconds: float = 0.12) -> None:
        self.rtc_enabled, self.seconds = rtc, seconds
        self.calls: list[dict] = []
        self.last_normalized_chunk = None

    def reset(self):
        pass

    def predict_action_chunk(self, observation, **rtc):
        n = len(self.calls)
        self.calls.append(rtc)
        time.sleep(self.seconds)
        chunk = np.repeat((100.0 * n + np.arange(8))[:, None], 2, axis=1).astype(np.float32)
        self.last_normalized_chunk = chunk / 10
        return chunk


WIDE = SafetyLimits(low=np.full(2, -1e6), high=np.full(2, 1e6), max_step=np.full(2, 1e6))


@pytest.mark.parametrize("rtc", [False, True])
def test_a_late_chunk_skips_the_actions_whose_time_passed(rtc):
    """A chunk computed from tick t's observation arrives d ticks later: its first d actions are skipped."""
    policy, robot = CountingPolicy(rtc), FakeRobot()
    report = ControlLoop(policy, robot, WIDE, rate_hz=20).run("t", ticks=30)
    sent = [float(a[0]) for _, a in robot.sent]
    assert report.stopped is None and len(report.delays) >= 3 and max(report.delays) >= 2
    for n, delay in enumerate(report.delays):
        from_chunk = [v for v in sent if 100 * n <= v < 100 * n + 8]
        if from_chunk:  # the chunk's first executed action is its action `delay`
            assert from_chunk == list(np.arange(100 * n + delay, 100 * n + delay + len(from_chunk))), (
                n,
                delay,
            )
    assert all(b > a for a, b in zip(sent, sent[1:], strict=False))  # time never runs backwards


def executed_per_chunk(robot: FakeRobot) -> dict[int, list[int]]:
    """CountingPolicy's actions as sent, grouped by the call that computed them: {call: [index, ...]}."""
    per_chunk: dict[int, list[int]] = {}
    for _, action in robot.sent:
        call, index = divmod(int(round(float(action[0]))), 100)
        per_chunk.setdefault(call, []).append(index)
    return per_chunk


def test_with_n_action_steps_each_chunk_runs_to_its_end_while_the_next_is_computed():
    """Whole chunks (n_action_steps = the chunk, as evaluation runs the tiny recipe): every chunk but the
    last is executed from the first action not yet in the past to its last, none cut short by the next."""
    policy, robot = CountingPolicy(rtc=False, seconds=0.075), FakeRobot()
    report = ControlLoop(policy, robot, WIDE, rate_hz=20, n_action_steps=8).run("t", ticks=20)
    assert report.stopped is None and report.ticks == 20
    per_chunk = executed_per_chunk(robot)
    assert per_chunk[0] == list(range(8))  # the first chunk, computed before the arm moved, runs whole
    assert len(report.delays) >= 3
    for call, delay in list(enumerate(report.delays))[1:-1]:
        # delay >= 1: the arm executed the previous chunk's last actions while this one was computed
        assert delay >= 1 and per_chunk[call] == list(range(delay, 8)), (call, delay, per_chunk)


def test_with_n_action_steps_the_next_chunk_takes_over_after_that_many_actions():
    policy, robot = CountingPolicy(rtc=False, seconds=0.02), FakeRobot()
    report = ControlLoop(policy, robot, WIDE, rate_hz=10, n_action_steps=4).run("t", ticks=16)
    per_chunk = executed_per_chunk(robot)
    assert report.stopped is None and per_chunk[0] == [0, 1, 2, 3]
    for call, delay in list(enumerate(report.delays))[1:-1]:
        assert per_chunk[call] == list(range(delay, 4)), (call, delay, per_chunk)
    with pytest.raises(ValueError, match="n_action_steps must be at least 1, got 0"):
        ControlLoop(policy, robot, WIDE, n_action_steps=0)


def test_real_time_chunking_gets_the_rest_of_the_current_chunk_and_the_delay():
    policy, robot = CountingPolicy(rtc=True), FakeRobot()
    report = ControlLoop(policy, robot, WIDE, rate_hz=20).run("t", ticks=30)
    assert report.rtc and policy.calls[0] == {}
    for n, call in enumerate(policy.calls[1:], start=1):
        leftover = np.asarray(call["prev_chunk_left_over"])[:, 0] * 10  # the previous chunk, normalised
        previous_end = 100 * (n - 1) + 8
        np.testing.assert_allclose(leftover, np.arange(previous_end - len(leftover), previous_end), atol=1e-4)
        assert 0 < len(leftover) <= 4  # what was not executed when it started (replanning at half a chunk)
        assert call["inference_delay"] == pytest.approx(np.ceil(0.12 * 20), abs=1)


@pytest.fixture(scope="module")
def tabletop_policy(data_dir, tmp_path_factory):
    from omnivla.inference import OmniVLAPolicy
    from omnivla.training.callbacks import export_policy
    from omnivla.training.train import build
    from tests.conftest import TINY_DATA, compose_config

    out = tmp_path_factory.mktemp("deploy_tabletop")
    module, _ = build(compose_config([f"data.dir={data_dir}", *TINY_DATA, "logger=csv"], out))
    return OmniVLAPolicy.from_pretrained(export_policy(module, out / "policy"))


def _tabletop():
    from omnivla.registry import SENSORS
    from omnivla.sim.tabletop import TabletopSim

    return TabletopSim({n: SENSORS.build(n) for n in ("thermal", "mmwave", "acoustic")})


def test_the_loop_drives_the_simulated_robot_with_an_omnivla_checkpoint(tabletop_policy):
    policy, sim = tabletop_policy, _tabletop()
    low, high = sim.action_bounds()
    limits = SafetyLimits(low, high, max_step=np.array([0.05, 0.05, 0.05, 1.0]))
    robot = SimulatedRobot(sim, "thermal", seed=4)
    report = ControlLoop(policy, robot, limits, rate_hz=15).run("pick up the cold can", ticks=12)
    assert report.ticks == 12 and report.stopped is None and len(robot.sent) == 12
    steps = np.diff(np.stack(robot.sent), axis=0)
    assert np.all(np.abs(steps) <= limits.max_step + 1e-6)
    stats = summary(report, 15)
    assert {"Calibrate", "Segment", "ComposeMasked", "policy"} <= set(stats["stages"])


def test_real_time_chunking_guides_the_chunk_to_continue_the_leftover(tabletop_policy):
    """lerobot's RTC on the SmolVLA backbone: the first ``inference_delay`` actions of the new chunk follow
    the leftover they were given (here one the policy would not choose), and without RTC they do not."""
    import torch

    policy = tabletop_policy
    observation = SimulatedRobot(_tabletop(), "thermal", seed=4).get_observation() | {
        "task": "pick up the cold can"
    }
    policy.enable_rtc(execution_horizon=8)
    try:
        torch.manual_seed(0)
        policy.predict_action_chunk(observation)
        leftover = policy.last_normalized_chunk[5:] + 0.5
        chunks = {}
        for enabled in (True, False):
            policy.policy.config.rtc_config.enabled = enabled
            torch.manual_seed(1)
            policy.predict_action_chunk(observation, inference_delay=3, prev_chunk_left_over=leftover)
            chunks[enabled] = policy.last_normalized_chunk
    finally:
        policy.policy.config.rtc_config = None
        policy.policy.init_rtc_processor()
    guided, plain = (float(np.abs(chunks[e][:3] - leftover[:3]).mean()) for e in (True, False))
    assert guided < 0.2 * plain, (guided, plain)
