"""The tests' commands (`python train.py ...`), started from a Python that has already imported the libraries.

A smoke `python train.py` spends 7 of its 11 seconds importing torch, torchvision, transformers, lerobot and
lightning, and the suite starts dozens of such commands: most of its CPU time went to those imports. Here a
command is a child forked from a warm interpreter (multiprocessing's forkserver, those libraries preloaded)
that runs the same script or module as ``__main__`` with the same argv, working directory and environment:
a new process with its own pid, exit status, signals and session, and nothing of the test process's state.
Only third-party libraries are preloaded: every ``omnivla`` import (plugin registration, resolvers) happens
in the command itself, as in a fresh interpreter. The tests that are about a fresh interpreter (train.py and
evaluate.py started as a user starts them, loading a policy in a new process, an entry-point plugin) call
`subprocess` directly.

``run`` and ``popen`` take `subprocess`'s arguments; a command that is not this interpreter or a console
script of its environment, or any command while ``OMNIVLA_TESTS_COLD=1`` is set, goes through `subprocess`.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import multiprocessing
import multiprocessing.connection
import multiprocessing.process
import os
import runpy
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import traceback
import types
import weakref
from pathlib import Path
from typing import IO, Any

#: the third-party libraries the commands import (about 7 s of each one's start-up on the CI machine)
PRELOAD = [
    "torch",
    "torchvision",
    "transformers",
    "lightning",
    "lerobot.datasets.lerobot_dataset",
    "lerobot.policies.smolvla.modeling_smolvla",
    "lerobot.policies.pi0.modeling_pi0",
    "matplotlib.pyplot",
    "hydra",
]
BIN = Path(sys.executable).parent
PIPE, DEVNULL, STDOUT = subprocess.PIPE, subprocess.DEVNULL, subprocess.STDOUT

_context: multiprocessing.context.BaseContext | None = None
_site_path: list[str] = []
_context_lock = threading.Lock()
#: `Process.start` polls every child that `multiprocessing` knows of, and a forkserver child's exit status is
#: 4 bytes that only one reader gets: a start in one thread could read the status of a command another thread
#: waits on, which then saw 255. Starts take this lock, and a started command leaves multiprocessing's list,
#: so only its own `Popen` (under its own lock) reads its status.
_start_lock = threading.Lock()


def _forkserver() -> tuple[multiprocessing.context.BaseContext, list[str]]:
    """The forkserver, and a new interpreter's sys.path without its first entry (the standard library and
    site-packages, as this environment's .pth files make them): a command gets that, not the test's path."""
    global _context
    with _context_lock:
        if _context is None:
            probe = [sys.executable, "-c", "import json, sys; print(json.dumps(sys.path[1:]))"]
            env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
            _site_path[:] = json.loads(subprocess.run(probe, capture_output=True, text=True, env=env).stdout)
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(PRELOAD)
            _context = context
        return _context, list(_site_path)


def script_of(args: list[str]) -> list[str] | None:
    """``[how, what, *argv]`` for a command the warm interpreter can run (``how``: path, module or code),
    None for any other executable."""
    exe = str(args[0])
    if exe == sys.executable and len(args) > 1:
        if args[1] == "-m":
            return ["module", args[2], *args[3:]]
        if args[1] == "-c":
            return ["code", args[2], *args[3:]]
        if not args[1].startswith("-"):
            return ["path", args[1], *args[2:]]
        return None
    path = Path(exe)
    if path.parent == BIN and path.is_file():  # a console script of this environment (lerobot-train)
        with open(path, "rb") as f:
            first = f.readline()
        if first.startswith(b"#!") and Path(first[2:].decode().strip()).name.startswith("python"):
            return ["path", exe, *args[1:]]
    return None


#: the ``stdout``/``stderr`` a forked command can take: the test process's own files and descriptors do not
#: reach it (it is the forkserver's child, not the test's), so any other goes through `subprocess`
OUTPUTS = (None, PIPE, DEVNULL, STDOUT)


def _open_output(spec: Any, path: Path) -> int | None:
    if spec == DEVNULL:
        return os.open(os.devnull, os.O_WRONLY)
    if spec == PIPE:
        return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    return None  # inherited (None) or joined to stdout (STDOUT)


def _child(
    script: list[str],
    cwd: str,
    env: dict[str, str],
    site_path: list[str],
    out: Any,
    err: Any,
    folder: str,
    new_session: bool,
):
    """In the forked process: become ``python <script>`` in ``cwd`` with ``env``, then exit as it would."""
    if new_session:
        os.setsid()
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    stdin = os.open(os.devnull, os.O_RDONLY)
    os.dup2(stdin, 0)
    out_fd = _open_output(out, Path(folder) / "stdout")
    err_fd = _open_output(err, Path(folder) / "stderr")
    if out_fd is not None:
        os.dup2(out_fd, 1)
    if err == STDOUT:
        os.dup2(1, 2)
    elif err_fd is not None:
        os.dup2(err_fd, 2)
    how, what, *argv = script
    sys.path[:] = [*(p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p), *site_path]
    import torch

    threads = env.get("OMP_NUM_THREADS")
    torch.set_num_threads(int(threads) if threads else os.cpu_count() or 1)
    code: Any = 0
    try:
        if how == "module":
            sys.argv = [what, *argv]
            sys.path.insert(0, cwd)
            runpy.run_module(what, run_name="__main__", alter_sys=True)
        elif how == "code":
            sys.argv = ["-c", *argv]
            sys.path.insert(0, "")
            main = types.ModuleType("__main__")
            sys.modules["__main__"] = main
            exec(compile(what, "<string>", "exec"), main.__dict__)
        else:
            sys.argv = [what, *argv]
            sys.path.insert(0, str(Path(what).resolve().parent))
            runpy.run_path(what, run_name="__main__")
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:  # as python does: die of SIGINT
        traceback.print_exc()
        _shutdown()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:
        traceback.print_exc()
        code = 1
    _shutdown()
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    sys.stderr.flush()
    os._exit(code)


def _shutdown() -> None:
    """What the interpreter does at exit: wait for non-daemon threads, run atexit handlers, flush."""
    threading._shutdown()  # noqa: SLF001
    atexit._run_exitfuncs()  # noqa: SLF001
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()


class Popen:
    """`subprocess.Popen`'s interface for a command forked from the warm interpreter."""

    def __init__(
        self,
        args: list[str],
        script: list[str],
        *,
        cwd: str | os.PathLike | None = None,
        env: dict[str, str] | None = None,
        stdout: Any = None,
        stderr: Any = None,
        text: bool = False,
        start_new_session: bool = False,
    ) -> None:
        self.args = args
        self.returncode: int | None = None
        self._folder = tempfile.mkdtemp(prefix="warm-")
        weakref.finalize(self, shutil.rmtree, self._folder, ignore_errors=True)
        self._text = text
        env = dict(os.environ if env is None else env)
        cwd = os.path.abspath(cwd or os.getcwd())
        context, site_path = _forkserver()
        self._process = context.Process(
            target=_child, args=(script, cwd, env, site_path, stdout, stderr, self._folder, start_new_session)
        )
        self._status_lock = threading.Lock()
        with _start_lock:
            self._process.start()
            multiprocessing.process._children.discard(self._process)  # noqa: SLF001
        self.pid = self._process.pid
        self.stdout = self._reader("stdout") if stdout == PIPE else None
        self.stderr = self._reader("stderr") if stderr == PIPE else None

    def _reader(self, name: str) -> IO:
        path = Path(self._folder) / name
        path.touch()
        return open(path, "r" if self._text else "rb")  # noqa: SIM115  (closed with the process)

    def poll(self) -> int | None:
        with self._status_lock:
            if self.returncode is None and self._process.exitcode is not None:
                self.returncode = self._process.exitcode
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        multiprocessing.connection.wait([self._process.sentinel], timeout)
        if self.poll() is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def communicate(self, timeout: float | None = None) -> tuple[Any, Any]:
        """The whole output once the command has ended; the streams are closed then, as subprocess does."""
        self.wait(timeout)
        outputs = []
        for stream in (self.stdout, self.stderr):
            outputs.append(None if stream is None else stream.read())
            if stream is not None:
                stream.close()
        return outputs[0], outputs[1]

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def __enter__(self) -> Popen:
        return self

    def __exit__(self, *exc) -> None:
        for stream in (self.stdout, self.stderr):
            if stream is not None:
                stream.close()
        self.wait()


def popen(args: list[str], **kwargs) -> Popen | subprocess.Popen:
    """`subprocess.Popen(args, **kwargs)`, forked from the warm interpreter when ``args`` is Python's."""
    args = [str(a) for a in args]
    if kwargs.pop("capture_output", False):
        kwargs["stdout"] = kwargs["stderr"] = PIPE
    cold = os.environ.get("OMNIVLA_TESTS_COLD") == "1"
    outputs = kwargs.get("stdout"), kwargs.get("stderr")
    script = None if cold or any(o not in OUTPUTS for o in outputs) else script_of(args)
    if script is None:
        return subprocess.Popen(args, **kwargs)
    return Popen(args, script, **kwargs)


def run(args: list[str], *, timeout: float | None = None, **kwargs) -> subprocess.CompletedProcess:
    """`subprocess.run(args, **kwargs)`, forked from the warm interpreter when ``args`` is Python's."""
    with popen(args, **kwargs) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
