"""The refresher asks at once for sensors first seen after start, and never serves an old task's phrases."""

import threading
import time

from omnivla.perception.refresher import PhraseRefresher
from omnivla.perception.segmenter import Prompter


class Echo(Prompter):
    def __init__(self):
        self.calls: list[tuple[str, str]] = []
        self.called = threading.Event()

    def phrases(self, task, rgb, sensor):
        self.calls.append((task, sensor))
        self.called.set()
        return [f"{task}:{sensor}"]


def wait_for(predicate, timeout=3.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def test_a_sensor_first_asked_after_start_is_refreshed_at_once_and_a_new_task_starts_clean():
    echo = Echo()
    refresher = PhraseRefresher(echo, period_s=60.0, initial={"thermal": ["drink can"]})
    try:
        refresher.start("find the cold can")
        assert refresher.current("thermal") == ["drink can"]  # never blocks: the initial phrases first
        assert wait_for(lambda: refresher.current("thermal") == ["find the cold can:thermal"])
        refresher.start("open the full box")
        # the initial phrases or already the new reply, never the previous task's
        assert refresher.current("thermal") in (["drink can"], ["open the full box:thermal"])
        assert wait_for(lambda: refresher.current("thermal") == ["open the full box:thermal"])
    finally:
        assert refresher.stop()
