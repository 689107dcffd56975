"""Service state files: atomic, intact, one per vehicle, locked while a service uses them."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from packtherm.service.onboard import state_store
from packtherm.service.onboard.resume import Resume


def test_round_trip_and_the_reasons_it_is_not_found(tmp_path):
    path = state_store.state_path(tmp_path, "bus-1")
    assert path.name == "bus-1.json"
    assert state_store.load(path, "bus-1").reason == "no state file"
    state_store.save(path, {"tick_time_s": 1000.0, "estimator": {"x": [1.0, 2.0]}}, "bus-1")
    got = state_store.load(path, "bus-1")
    assert got.reason == "found" and got.state["estimator"] == {"x": [1.0, 2.0]}
    assert state_store.load(path, "bus-2").reason.startswith("for another vehicle ('bus-1')")
    state_store.save(path, {"estimator": {}}, "bus-1")  # no tick time: not resumable
    assert state_store.load(path, "bus-1").reason == "corrupt (no tick_time_s)"


def test_resumed_only_after_its_tick_and_within_its_age_on_the_frames_clock():
    state = {"tick_time_s": 1000.0, "pipeline": {"tick": 7}}
    assert (
        Resume(dict(state), "found", 600)
        .settle(999.0)
        .startswith(
            "not resumed: saved at 1970-01-01 00:16:40 UTC on the frames' clock, 1 s after this "
            "run's first tick"
        )
    )
    stale = Resume(dict(state), "found", 600)
    assert stale.settle(1700.0).startswith("not resumed: stale (saved 700 s before")
    fresh = Resume(dict(state), "found", 600)
    assert fresh.origin(1012.4) == 1013.0  # the saved run's grid goes on
    assert fresh.resumed and fresh.gap_s == 13
    assert fresh.reason == "resumed (saved 13 s before the first tick, at tick 7)"


def test_a_corrupt_file_is_reported_kept_aside_and_ignored(tmp_path):
    path = tmp_path / "bus-1.json"
    path.write_bytes(b'{"schema": "packtherm.service-state/2", "vehic')
    got = state_store.load(path, "bus-1")
    assert got.state is None and got.reason.startswith("corrupt (JSONDecodeError")
    assert not path.exists() and (tmp_path / "bus-1.json.corrupt").exists()
    path.write_text(json.dumps({"schema": "other/1"}))
    assert state_store.load(path, "bus-1").reason.startswith("corrupt (schema")


def test_a_second_holder_of_the_lock_is_told_who_has_it(tmp_path):
    path = state_store.state_path(tmp_path, "bus-1")
    first, second = state_store.StateLock(path), state_store.StateLock(path)
    assert first.acquire() is None
    assert second.acquire() == f"in use by another packtherm process (pid {os.getpid()})"
    first.release()
    assert second.acquire() is None


WRITER = """
import sys, time
from pathlib import Path
from packtherm.service.onboard import state_store
path = Path(sys.argv[1])
big = {"tick_time_s": 1.0, "history": [float(i) for i in range(200_000)]}
k = 0
while True:
    state_store.save(path, {**big, "k": k}, "bus-1")
    k += 1
"""


def test_kill_9_at_any_moment_never_leaves_a_torn_file(tmp_path):
    path = tmp_path / "bus-1.json"
    for delay in (0.3, 0.45, 0.6, 0.8):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        got = state_store.load(path, "bus-1")
        assert got.reason == "found", got.reason
        assert len(got.state["history"]) == 200_000
