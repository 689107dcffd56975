"""Hostile CAN input through the whole service (tests/fuzz_inputs.py; ten minutes of it:
bench/bench_fuzz.py): fuzzed candump logs and fuzzed frames. No exception escapes, every
payload is valid JSON that follows its schema, and the health counters account for every
line and frame: lines = frames read + unreadable entries, frames read = frames seen, and
frames seen = frames used + frames rejected by reason."""

from __future__ import annotations

import random
import re
import subprocess
import sys

import can
import pytest
from fuzz_inputs import accounted, drive_lines, run_fuzzed_frames, run_fuzzed_log, write_fuzzed_log
from service_helpers import BUNDLED_LOG


@pytest.fixture(scope="module")
def lines():
    return drive_lines(BUNDLED_LOG, 120.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_fuzzed_log_through_the_service_is_accounted_for_line_by_line(tmp_path, lines, seed):
    run = run_fuzzed_log(seed, lines, tmp_path / "fuzzed.log", rate=0.2)
    c = run["health"]["can"]
    assert c["frames_seen"] + c["unreadable_log_entries"] == run["made"]["entries"]
    assert accounted(c) and c["frames_used"] > 0
    assert sum(c["rejected"].values()) > 0 and c["unreadable_log_entries"] > 0
    assert run["count"]["estimate"] > 60 and run["count"]["forecast"] > 0


@pytest.mark.parametrize("seed", [1, 2])
def test_fuzzed_frames_through_the_service_are_each_accounted_for(seed):
    run = run_fuzzed_frames(seed, list(can.LogReader(str(BUNDLED_LOG)))[:4000])
    c = run["health"]["can"]
    assert c["frames_seen"] == run["given"] and accounted(c)
    for reason in ("bad_timestamp", "timestamp_backwards", "wrong_dlc", "error_frame",
                   "remote_frame", "unknown_id"):  # fmt: skip
        assert c["rejected"][reason] > 0, reason
    assert run["count"]["forecast"] > 60


@pytest.mark.slow
def test_packtherm_run_on_a_fuzzed_log_skips_counts_and_exits_0(tmp_path, lines):
    log = tmp_path / "fuzzed.log"
    made = write_fuzzed_log(random.Random(28), lines, log, rate=0.2)
    proc = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "run", "--log", str(log), "--speed", "0",
         "--no-state", "--listen", "tcp/127.0.0.1:0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    skipped = int(re.search(r"(\d+) unreadable line\(s\) skipped", proc.stderr).group(1))
    assert 0 < skipped < made["entries"]
    assert re.search(r"packtherm run: \d+ ticks, \d+ forecasts published", proc.stderr)
