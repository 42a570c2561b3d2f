"""tests/helpers/warm.py: a command forked from the warm interpreter behaves as the same command started by
`subprocess` (argv, cwd, environment, output, exit status, signals), with the libraries already imported and
nothing of omnivla."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.helpers import warm

PROBE = """
import json, os, sys
print(json.dumps({
    "argv": sys.argv, "cwd": os.getcwd(), "probe": os.environ.get("WARM_PROBE"), "name": __name__,
    "path": sys.path, "preloaded": "torch" in sys.modules and "lightning" in sys.modules,
    "omnivla": any(m == "omnivla" or m.startswith("omnivla.") for m in sys.modules),
}))
print("to stderr", file=sys.stderr)
sys.exit(int(sys.argv[1]))
"""


def both(args: list[str], **kwargs) -> tuple[subprocess.CompletedProcess, subprocess.CompletedProcess]:
    cold = subprocess.run(args, capture_output=True, text=True, timeout=120, **kwargs)
    forked = warm.run(args, capture_output=True, text=True, timeout=120, **kwargs)
    return cold, forked


def test_a_forked_script_sees_what_a_new_interpreter_sees(tmp_path):
    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    env = {**os.environ, "WARM_PROBE": "yes", "PYTHONPATH": str(tmp_path / "lib")}
    cold, forked = both([sys.executable, str(script), "3", "x y"], cwd=tmp_path, env=env)
    assert forked.returncode == cold.returncode == 3
    seen, expected = json.loads(forked.stdout), json.loads(cold.stdout)
    assert seen["preloaded"] and not expected["preloaded"]  # torch and lightning imported before it began
    assert not seen["omnivla"]  # omnivla is imported by the command itself, as in a new interpreter
    for key in ("argv", "cwd", "probe", "name", "path"):
        assert seen[key] == expected[key], key
    assert seen["probe"] == "yes" and seen["argv"][1:] == ["3", "x y"] and seen["name"] == "__main__"
    assert forked.stderr == cold.stderr == "to stderr\n"


def test_a_module_and_a_code_string_run_as_with_python(tmp_path):
    (tmp_path / "probe_module.py").write_text(PROBE)
    cold, forked = both([sys.executable, "-m", "probe_module", "0"], cwd=tmp_path)
    assert forked.returncode == cold.returncode == 0
    seen, expected = json.loads(forked.stdout), json.loads(cold.stdout)
    assert (
        seen["argv"] == expected["argv"] and seen["path"] == expected["path"]
    )  # the module's full path, cwd
    cold, forked = both([sys.executable, "-c", PROBE, "5"], cwd=tmp_path)
    assert forked.returncode == cold.returncode == 5
    seen, expected = json.loads(forked.stdout), json.loads(cold.stdout)
    assert seen["argv"] == ["-c", "5"] and seen["path"] == expected["path"]


def test_an_uncaught_error_exits_1_with_its_traceback(tmp_path):
    cold, forked = both([sys.executable, "-c", "raise ValueError('no such sensor')"], cwd=tmp_path)
    assert forked.returncode == cold.returncode == 1
    assert "Traceback" in forked.stderr and "ValueError: no such sensor" in forked.stderr
    cold, forked = both([sys.executable, "-c", "import sys; sys.exit('bad input')"], cwd=tmp_path)
    assert forked.returncode == cold.returncode == 1 and forked.stderr == cold.stderr == "bad input\n"


def test_a_killed_command_reports_the_signal_and_can_lead_its_own_session(tmp_path):
    proc = warm.popen(
        [sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"],
        stdout=warm.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while proc.stdout.read(2) != "up":  # its output arrives while it runs
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    assert proc.pid != os.getpid() and os.getpgid(proc.pid) == proc.pid
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=60) == -signal.SIGKILL


def test_a_timeout_is_subprocess_s(tmp_path):
    with pytest.raises(subprocess.TimeoutExpired):
        warm.run([sys.executable, "-c", "import time; time.sleep(60)"], timeout=1)


def test_other_executables_and_cold_mode_go_through_subprocess(monkeypatch):
    assert warm.script_of(["/bin/echo", "hi"]) is None
    proc = warm.popen(["/bin/echo", "hi"], stdout=warm.PIPE, text=True)
    assert isinstance(proc, subprocess.Popen) and proc.communicate(timeout=60)[0] == "hi\n"
    monkeypatch.setenv("OMNIVLA_TESTS_COLD", "1")
    proc = warm.popen([sys.executable, "-c", "pass"])
    assert isinstance(proc, subprocess.Popen) and proc.wait(timeout=120) == 0


def test_a_command_started_while_another_is_waited_on_leaves_its_exit_status(monkeypatch):
    """tests/test_docs.py's runner starts commands in some threads while others wait on theirs. A start polls
    every child multiprocessing knows, and a forkserver child's exit status is 4 bytes that only one reader
    gets: a start that read it first left the waiting thread with 255 (a documented command "failed" with no
    error). The waiting thread's read is slowed here, so that any other read of the status comes first."""
    import threading
    from multiprocessing import connection, popen_forkserver

    read_signed = popen_forkserver.forkserver.read_signed

    def slow_read_signed(fd):
        if threading.current_thread().name == "waiter":
            time.sleep(0.5)
        return read_signed(fd)

    monkeypatch.setattr(popen_forkserver.forkserver, "read_signed", slow_read_signed)
    first = warm.popen([sys.executable, "-c", "raise SystemExit(3)"])
    assert connection.wait([first._process.sentinel], timeout=120)  # it has ended; its status is unread
    waited: list[int] = []
    waiter = threading.Thread(target=lambda: waited.append(first.wait(timeout=120)), name="waiter")
    waiter.start()
    time.sleep(0.1)  # the waiter is reading the status
    second = warm.popen([sys.executable, "-c", "raise SystemExit(4)"])
    waiter.join(timeout=120)
    assert waited == [3] and second.wait(timeout=120) == 4
