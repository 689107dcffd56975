"""The service's persisted state: one file per vehicle, written atomically, locked while in use.

The estimator's state and the forecaster's input history are saved as one JSON document,
`{state_dir}/{vehicle_id}.json`, every few seconds and on shutdown: written to a temporary
file in the same directory, fsync'ed, renamed over the old one and the directory fsync'ed,
so a `kill -9` or a full disk at any moment leaves either the old or the new file, never a
torn one. A document carries its vehicle, the cell and model files' hashes (the runner
checks those) and the time of its last tick on the frames' clock (`tick_time_s`), which
decides whether a run may resume it (`packtherm.service.onboard.resume`). A corrupt file is
reported and kept beside as `*.corrupt` for inspection, not deleted.

`StateLock` holds `{vehicle_id}.lock` (flock) while a service uses the state, so a second
instance for the same vehicle and directory neither resumes nor overwrites it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA = "packtherm.service-state/2"


@dataclass(frozen=True)
class Loaded:
    """What `load` found: the state to resume (or None) and why not, if not."""

    state: dict[str, Any] | None
    reason: str  # "found", "no state file", "corrupt (...)", "for another vehicle (...)"


def state_path(directory: Path, vehicle_id: str) -> Path:
    """The vehicle's state file (the config refuses an id that is not a file name)."""
    return Path(directory) / f"{vehicle_id}.json"


def save(
    path: Path, state: dict[str, Any], vehicle_id: str, now_unix_s: float | None = None
) -> None:
    """Write `state` atomically (module docstring); raises OSError if it cannot."""
    doc = {
        "schema": SCHEMA,
        "vehicle_id": vehicle_id,
        "saved_unix_s": time.time() if now_unix_s is None else now_unix_s,
        **state,
    }
    data = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def load(path: Path, vehicle_id: str) -> Loaded:
    """The saved state if it is intact and this vehicle's, else None and the reason."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return Loaded(None, "no state file")
    except OSError as exc:
        return Loaded(None, f"unreadable ({exc.strerror})")
    try:
        doc = json.loads(raw)
        if not isinstance(doc, dict):
            raise ValueError("not a JSON object")
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        _keep_corrupt(path)
        return Loaded(None, f"corrupt ({type(exc).__name__}: {str(exc)[:80]})")
    if doc.get("schema") != SCHEMA:
        _keep_corrupt(path)
        return Loaded(None, f"corrupt (schema {doc.get('schema')!r}, expected {SCHEMA!r})")
    if doc.get("vehicle_id") != vehicle_id:
        return Loaded(None, f"for another vehicle ({doc.get('vehicle_id')!r})")
    tick_time = doc.get("tick_time_s")
    if isinstance(tick_time, bool) or not isinstance(tick_time, int | float):
        _keep_corrupt(path)
        return Loaded(None, "corrupt (no tick_time_s)")
    if not math.isfinite(tick_time):
        _keep_corrupt(path)
        return Loaded(None, f"corrupt (tick_time_s {tick_time!r})")
    return Loaded(doc, "found")


def _keep_corrupt(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.replace(path, path.with_name(path.name + ".corrupt"))


class StateLock:
    """An exclusive lock on `{vehicle_id}.lock` beside the state (released at exit, also by
    `kill -9`: the kernel drops a dead process's flock)."""

    def __init__(self, state_file: Path) -> None:
        self.path = state_file.with_suffix(".lock")
        self._fd: int | None = None

    def acquire(self) -> str | None:
        """None once held; else why not ("in use by pid N"); an unwritable directory is not
        a reason (the saves then fail and say so)."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            return f"in use by another packtherm process (pid {holder})"
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None
