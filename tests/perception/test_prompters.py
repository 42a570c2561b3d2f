"""VLM reply validation, the openai prompter with a fake client, and the background refresher."""

from __future__ import annotations

import json
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from omnivla.perception.refresher import PhraseRefresher
from omnivla.perception.segmenter import Prompter
from omnivla.perception.vlm_reply import PromptReplyError, parse_phrases
from omnivla.registry import PROMPTERS
from omnivla_plugins.prompters.openai_vlm import PrompterError

SENSORS = ["thermal", "mmwave"]


def test_parse_accepts_clean_fenced_and_bare_list_replies():
    assert parse_phrases('{"thermal": ["Drink can.", " hot  mug"], "mmwave": ["box"]}', SENSORS) == {
        "thermal": ["drink can", "hot mug"],
        "mmwave": ["box"],
    }
    assert parse_phrases('```json\n{"thermal": ["can"], "mmwave": ["box", "none"]}\n```', SENSORS)[
        "mmwave"
    ] == ["box"]
    assert parse_phrases('["cup"]', ["thermal"]) == {"thermal": ["cup"]}


@pytest.mark.parametrize(
    ("reply", "match"),
    [
        ("Sure! The objects are a can and a box.", "not JSON"),
        ('{"thermal": ["can"]', "not JSON"),
        ('{"thermal": [], "mmwave": ["box"]}', "names no object for sensor 'thermal'"),
        (
            '{"thermal": ["none", "object", "I cannot see any relevant item here"], "mmwave": ["box"]}',
            "names no object",
        ),
        ('{"thermal": ["can"]}', "no phrases for sensor 'mmwave'"),
        ('{"thermal": "can", "mmwave": ["box"]}', "must be a list"),
        ('"can"', "must be a JSON object"),
    ],
)
def test_parse_rejects_malformed_empty_and_off_topic_replies(reply, match):
    with pytest.raises(PromptReplyError, match=match):
        parse_phrases(reply, SENSORS)


class FakeClient:
    """``client.chat.completions.create`` returning canned replies (or raising canned errors) in order."""

    def __init__(self, replies):
        self.replies = list(replies)
        self.requests = []
        self.chat = SimpleNamespace(completions=SimpleNamespace(create=self.create))

    def create(self, **request):
        self.requests.append(request)
        reply = self.replies.pop(0)
        if isinstance(reply, Exception):
            raise reply
        return SimpleNamespace(choices=[SimpleNamespace(message=SimpleNamespace(content=reply))])


def openai_prompter(client, sleeps):
    return PROMPTERS.build(
        "openai", sensors=SENSORS, client=client, sleep=sleeps.append, max_retries=3, backoff_s=0.5
    )


def test_openai_prompter_one_request_for_all_sensors_with_the_frame_as_jpeg():
    client = FakeClient([json.dumps({"thermal": ["drink can"], "mmwave": ["cardboard box"]})])
    p = openai_prompter(client, [])
    rgb = np.zeros((48, 64, 3), np.uint8)
    assert p.phrases("pick up the can", rgb, "thermal") == ["drink can"]
    assert p.phrases("pick up the can", rgb, "mmwave") == ["cardboard box"]
    assert len(client.requests) == 1
    request = client.requests[0]
    assert request["model"] == "gpt-4o" and request["timeout"] == 20.0
    content = request["messages"][1]["content"]
    assert "pick up the can" in content[0]["text"]
    assert content[1]["image_url"]["url"].startswith("data:image/jpeg;base64,")


def test_openai_prompter_retries_bad_replies_and_errors_with_backoff_then_gives_up():
    good = json.dumps({"thermal": ["can"], "mmwave": ["box"]})
    sleeps: list[float] = []
    p = openai_prompter(
        FakeClient(["not json", TimeoutError("slow"), '{"thermal": [], "mmwave": []}', good]), sleeps
    )
    assert p.phrases("task", None, "thermal") == ["can"]
    assert sleeps == [0.5, 1.0, 2.0]
    sleeps.clear()
    p = openai_prompter(FakeClient(["nope"] * 4), sleeps)
    with pytest.raises(PrompterError, match="after 4 tries: reply is not JSON"):
        p.phrases("task", None, "thermal")
    assert len(sleeps) == 3


def test_openai_prompter_without_client_names_the_extra_or_the_key(monkeypatch):
    p = PROMPTERS.build("openai")
    try:
        import openai  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"omnivla\[openai\]"):
            p.phrases("task", None, "thermal")
        return
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(PrompterError, match="OPENAI_API_KEY"):
        p.phrases("task", None, "thermal")


class FakePrompter(Prompter):
    """Slow, failing or hanging on demand; counts calls."""

    registry_name = "fake"

    def __init__(self, delay=0.0, fail_after=None, hang=None):
        self.delay, self.fail_after, self.hang = delay, fail_after, hang
        self.calls = 0

    def phrases(self, task, rgb, sensor):
        self.calls += 1
        if self.hang is not None:
            self.hang.wait()
        time.sleep(self.delay)
        if self.fail_after is not None and self.calls > self.fail_after:
            raise RuntimeError("vlm down")
        return [f"{task} {sensor} {self.calls}"]


def wait_for(cond, timeout=3.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return False


def test_refresher_never_blocks_on_a_slow_prompter_and_refreshes_periodically():
    r = PhraseRefresher(
        FakePrompter(delay=0.2), sensors=["thermal"], period_s=0.05, initial={"thermal": ["can"]}
    )
    r.start("pick")
    t0 = time.perf_counter()
    assert r.current("thermal") == ["can"]  # the slow first call is still running
    assert time.perf_counter() - t0 < 0.05
    assert wait_for(lambda: r.current("thermal") == ["pick thermal 1"])
    assert wait_for(lambda: r.refreshes >= 2)
    assert r.stop(timeout=1.0)


def test_refresher_keeps_the_last_good_phrases_when_the_prompter_fails(caplog):
    r = PhraseRefresher(FakePrompter(fail_after=1), sensors=["thermal"], period_s=0.01)
    r.start("pick")
    assert wait_for(lambda: r.failures >= 3)
    assert r.current("thermal") == ["pick thermal 1"]
    assert isinstance(r.last_error, RuntimeError) and "keeping the last phrases" in caplog.text
    assert r.stop()


def test_refresher_survives_a_hanging_prompter_and_shuts_down():
    hang = threading.Event()
    prompter = FakePrompter(hang=hang)
    r = PhraseRefresher(prompter, sensors=["thermal"], period_s=0.01, default=["object"])
    r.start("pick")
    assert wait_for(lambda: prompter.calls == 1)
    t0 = time.perf_counter()
    assert r.current("thermal") == ["object"]
    assert not r.stop(timeout=0.1)  # the worker hangs: abandoned, not joined forever
    assert time.perf_counter() - t0 < 0.5
    hang.set()  # the late reply of the abandoned worker is discarded
    time.sleep(0.05)
    assert r.current("thermal") == ["object"]


def test_refresher_new_task_abandons_a_hung_worker():
    hang = threading.Event()
    prompter = FakePrompter(hang=hang)
    r = PhraseRefresher(prompter, sensors=["thermal"], period_s=10.0)
    r.start("first")
    assert wait_for(lambda: prompter.calls == 1)
    prompter.hang = None
    r.start("second")
    assert wait_for(lambda: r.current("thermal")[0].startswith("second"))
    hang.set()
    time.sleep(0.05)
    assert r.current("thermal")[0].startswith("second")
    assert r.stop()


def test_refreshing_prompter_plugin_wraps_another_prompter():
    p = PROMPTERS.build(
        "refreshing", inner={"plugin": "static", "phrases": {"thermal": ["mug"]}}, period_s=0.01, initial={}
    )
    first = p.phrases("task", None, "thermal")
    assert first in (["object"], ["mug"])
    assert wait_for(lambda: p.phrases("task", None, "thermal") == ["mug"])
    assert p.close()
    with pytest.raises(ValueError, match="period_s"):
        PhraseRefresher(FakePrompter(), period_s=0)
