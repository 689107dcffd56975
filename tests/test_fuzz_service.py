"""Hostile CAN input through the whole service (tests/fuzz_inputs.py; ten minutes of it:
bench/bench_fuzz.py): fuzzed candump logs and fuzzed frames. No exception escapes, every
payload is valid JSON that follows its schema, and the health counters account for every
line and frame: lines = frames read + unreadable entries, frames read = frames seen, and
frames seen = frames used + frames rejected by reason."""

from __future__ import annotations

import json
import random
import re
import subprocess
import sys

import can
import pytest
from fuzz_inputs import FrameSource, drive_lines, fuzzed_frames, write_fuzzed_log
from service_helpers import BUNDLED_LOG, check_payload

from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner


class CheckingSink:
    """Every payload as strict JSON (no NaN), a sample of each kind against its schema."""

    def __init__(self) -> None:
        self.count: dict[str, int] = {}
        self.last: dict[str, dict] = {}

    def put(self, kind: str, payload: dict) -> bool:
        json.dumps(payload, allow_nan=False)
        n = self.count[kind] = self.count.get(kind, 0) + 1
        if n % 97 == 1:
            check_payload(kind, payload)
        self.last[kind] = payload
        return True


def accounted(can_health: dict) -> bool:
    return can_health["frames_seen"] == can_health["frames_used"] + sum(
        can_health["rejected"].values()
    )


@pytest.fixture(scope="module")
def lines():
    return drive_lines(BUNDLED_LOG, 120.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_fuzzed_log_through_the_service_is_accounted_for_line_by_line(tmp_path, lines, seed):
    log = tmp_path / "fuzzed.log"
    made = write_fuzzed_log(random.Random(seed), lines, log, rate=0.2)
    sink = CheckingSink()
    runner = Runner(load_config(env={}), sink, log_path=log, speed=0, save_state=False)
    runner.run()
    health = runner.health()
    check_payload("health", {**sink.last["health"], **health})
    c = health["can"]
    assert c["frames_seen"] + c["unreadable_log_entries"] == made["entries"]
    assert accounted(c) and c["frames_used"] > 0
    assert sum(c["rejected"].values()) > 0 and c["unreadable_log_entries"] > 0
    assert sink.count["estimate"] > 60 and sink.count["forecast"] > 0


@pytest.mark.parametrize("seed", [1, 2])
def test_fuzzed_frames_through_the_service_are_each_accounted_for(seed):
    frames = list(can.LogReader(str(BUNDLED_LOG)))[:4000]
    source = FrameSource(fuzzed_frames(random.Random(seed), frames))
    sink = CheckingSink()
    runner = Runner(load_config(env={}), sink, frame_source=source, save_state=False)
    runner.run()
    c = runner.health()["can"]
    assert c["frames_seen"] == source.given and accounted(c)
    for reason in ("bad_timestamp", "timestamp_backwards", "wrong_dlc", "error_frame",
                   "remote_frame", "unknown_id"):  # fmt: skip
        assert c["rejected"][reason] > 0, reason
    assert sink.count["forecast"] > 60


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
