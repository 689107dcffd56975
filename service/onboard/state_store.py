"""The service's persisted state: written atomically, resumed only when fresh and intact.

The estimator's state and the forecaster's input history are saved as one JSON document
every few seconds and on shutdown: written to a temporary file in the same directory,
fsync'ed, renamed over the old one and the directory fsync'ed, so a `kill -9` at any
moment leaves either the old or the new file, never a torn one. On start a file is
resumed only if it parses, carries this schema and vehicle, and is younger than the
configured age; otherwise the reason is reported and the service starts fresh (a corrupt
file is kept beside as `*.corrupt` for inspection, not deleted).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA = "packtherm.service-state/1"


@dataclass(frozen=True)
class Loaded:
    """What `load` found: the state to resume (or None) and why not, if not."""

    state: dict[str, Any] | None
    reason: str  # "resumed", "no state file", "stale (...)", "corrupt (...)", ...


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
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o600)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def load(path: Path, vehicle_id: str, max_age_s: float, now_unix_s: float | None = None) -> Loaded:
    """The saved state if it is resumable (module docstring), else None and the reason."""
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
    except (ValueError, UnicodeDecodeError) as exc:
        _keep_corrupt(path)
        return Loaded(None, f"corrupt ({type(exc).__name__}: {str(exc)[:80]})")
    if doc.get("schema") != SCHEMA:
        _keep_corrupt(path)
        return Loaded(None, f"corrupt (schema {doc.get('schema')!r}, expected {SCHEMA!r})")
    if doc.get("vehicle_id") != vehicle_id:
        return Loaded(None, f"for another vehicle ({doc.get('vehicle_id')!r})")
    saved = doc.get("saved_unix_s")
    now = time.time() if now_unix_s is None else now_unix_s
    if not isinstance(saved, int | float):
        _keep_corrupt(path)
        return Loaded(None, "corrupt (no saved_unix_s)")
    age = now - float(saved)
    if not 0.0 <= age <= max_age_s:
        return Loaded(None, f"stale ({age:.0f} s old, resumed up to {max_age_s:g} s)")
    return Loaded(doc, "resumed")


def _keep_corrupt(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.replace(path, path.with_name(path.name + ".corrupt"))
