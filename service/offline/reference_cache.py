"""File cache of physics-reference results, keyed by everything that determines them.

A result is stored under a hash of its request (the command, its inputs, an input file's
bytes, the parameter-set version and PyBaMM's version), so a second identical request
copies the cached file instead of re-solving the DFN. The cache lives in
$PACKTHERM_CACHE_DIR, else $XDG_CACHE_HOME/packtherm/reference, else
~/.cache/packtherm/reference. A cache that cannot be written is not an error.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

from packtherm.service.environment import CACHE_ENV


def cache_dir() -> Path:
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "packtherm" / "reference"


def cache_key(fields: dict[str, Any]) -> str:
    """A short stable hash of the request's fields."""
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def copy_from_cache(key: str, out: Path) -> Path | None:
    """Copy the cached result to `out`; the cached file's path, or None if not cached.

    Raises OSError if `out` cannot be written."""
    cached = cache_dir() / f"{key}.csv"
    if not cached.is_file():
        return None
    shutil.copyfile(cached, out)
    return cached


def store_in_cache(key: str, out: Path) -> str | None:
    """Keep a copy of `out` under `key` (atomically); a note if the cache is unwritable."""
    d = cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f"{key}.{os.getpid()}.csv.tmp"  # two writers of one key never share it
        shutil.copyfile(out, tmp)
        tmp.replace(d / f"{key}.csv")
    except OSError as exc:
        return f"cache not written ({exc.strerror}: {d})"
    return None
