"""Folders written so that a reader never sees half of one: written aside, then renamed."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path


@contextlib.contextmanager
def exclusive(root: Path) -> Iterator[None]:
    """One process at a time writes ``root`` (a ``<root>.lock`` file lock): parallel jobs and DDP ranks that
    would write the same folder wait, then find it written."""
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.with_name(root.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def write_aside(root: Path, write: Callable[[Path], object]) -> Path:
    """``write(<root>.partial)``, then rename it to ``root``: readers never see a half-written dataset, and
    a leftover from an interrupted run is cleared first."""
    tmp = root.with_name(root.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    write(tmp)
    tmp.rename(root)
    return root


def write_once(folder: Path, marker: dict, write) -> Path:
    """Write assets into ``folder`` unless an identical set is already there (atomic via rename)."""
    stamp = folder / "omnivla_tiny.json"
    if stamp.exists() and json.loads(stamp.read_text()) == marker:
        return folder
    tmp = folder.with_name(f".{folder.name}.tmp-{os.getpid()}")
    tmp.mkdir(parents=True, exist_ok=True)
    write(tmp)
    (tmp / "omnivla_tiny.json").write_text(json.dumps(marker, sort_keys=True))
    if folder.exists():
        shutil.rmtree(folder, ignore_errors=True)
    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        tmp.rename(folder)
    except OSError:  # another process won the race; its files are identical
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
