"""Service state files: atomic, resumed only when fresh, intact and for this vehicle."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from packtherm.service.onboard import state_store


def test_round_trip_and_the_reasons_it_is_not_resumed(tmp_path):
    path = tmp_path / "state.json"
    assert state_store.load(path, "bus-1", 600).reason == "no state file"
    state_store.save(path, {"estimator": {"x": [1.0, 2.0]}}, "bus-1", now_unix_s=1000.0)
    got = state_store.load(path, "bus-1", 600, now_unix_s=1100.0)
    assert got.reason == "resumed" and got.state["estimator"] == {"x": [1.0, 2.0]}
    assert state_store.load(path, "bus-2", 600, now_unix_s=1100.0).reason.startswith("for another")
    stale = state_store.load(path, "bus-1", 600, now_unix_s=2000.0)
    assert stale.state is None and stale.reason.startswith("stale (1000 s old")
    assert path.exists()  # a stale file is left as it is


def test_a_corrupt_file_is_reported_kept_aside_and_ignored(tmp_path):
    path = tmp_path / "state.json"
    path.write_bytes(b'{"schema": "packtherm.service-state/1", "vehic')
    got = state_store.load(path, "bus-1", 600)
    assert got.state is None and got.reason.startswith("corrupt (JSONDecodeError")
    assert not path.exists() and (tmp_path / "state.json.corrupt").exists()
    path.write_text(json.dumps({"schema": "other/1"}))
    assert state_store.load(path, "bus-1", 600).reason.startswith("corrupt (schema")


WRITER = """
import sys, time
from pathlib import Path
from packtherm.service.onboard import state_store
path = Path(sys.argv[1])
big = {"history": [float(i) for i in range(200_000)]}
k = 0
while True:
    state_store.save(path, {**big, "k": k}, "bus-1")
    k += 1
"""


def test_kill_9_at_any_moment_never_leaves_a_torn_file(tmp_path):
    path = tmp_path / "state.json"
    for delay in (0.3, 0.45, 0.6, 0.8):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        got = state_store.load(path, "bus-1", 3600)
        assert got.reason == "resumed", got.reason
        assert len(got.state["history"]) == 200_000
