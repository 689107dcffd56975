"""Helpers for the onboard service's tests: short CAN logs cut from the bundled one, free
loopback ports, payload schema checks, and a plain eclipse-zenoh subscriber process."""

from __future__ import annotations

import gzip
import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import jsonschema

from packtherm.deploy import bundled

REPO = Path(__file__).resolve().parents[1]
BUNDLED_LOG = bundled("logs/bus-route-aggressive-25c.log.gz")
SCHEMAS = {
    p.name.split(".")[0]: json.loads(p.read_text())
    for p in (REPO / "docs" / "schemas").glob("*.json")
}
CELL_TEMP_ID = 929  # BMS_CellTemp in the bundled DBC


def cut_log(
    out: Path,
    start_s: float = 0.0,
    end_s: float = 1e9,
    drop: Callable[[float, can.Message], bool] | None = None,
) -> Path:
    """The bundled log's frames in [start_s, end_s) of its own time, minus `drop`ped ones."""
    frames = list(can.LogReader(str(BUNDLED_LOG)))
    t0 = frames[0].timestamp
    kept = [
        m for m in frames
        if start_s <= m.timestamp - t0 < end_s and not (drop and drop(m.timestamp - t0, m))
    ]  # fmt: skip
    with can.Logger(str(out)) as logger:
        for m in kept:
            logger.on_message_received(m)
    return out


def repeated_log(out: Path, copies: int, source: Path = BUNDLED_LOG) -> float:
    """`source` (candump) `copies` times end to end, each copy's stamps shifted on by the
    log's span plus a second: a longer drive with a seam at each copy (the SOC and the
    temperature jump back to the start's). The span written, s."""
    with gzip.open(source, "rt") if source.suffix == ".gz" else source.open() as f:
        lines = f.readlines()
    stamps = [float(x[1 : x.index(")")]) for x in lines]
    span = stamps[-1] - stamps[0] + 1.0
    with out.open("w") as f:
        for c in range(copies):
            for ts, x in zip(stamps, lines, strict=True):
                f.write(f"({ts + c * span:.6f}){x[x.index(')') + 1 :]}")
    return copies * span


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def check_payload(kind: str, payload: dict[str, Any]) -> None:
    """Raise if the payload does not follow docs/schemas/<kind>.schema.json."""
    jsonschema.validate(payload, SCHEMAS[kind])


SUBSCRIBER = r"""
import json, sys, threading, time, zenoh
from zenoh.ext import HistoryConfig, RecoveryConfig, declare_advanced_subscriber
endpoint, key, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
lock = threading.Lock()
def emit(record):
    # one write per line, under a lock: print() writes the text and its newline apart, so
    # zenoh's callback thread and the main thread could run two records onto one line
    with lock:
        sys.stdout.write(json.dumps(record) + "\n")
        sys.stdout.flush()
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
conf.insert_json5("scouting/multicast/enabled", "false")
t0 = time.monotonic()
def on_sample(s):
    emit({"key": str(s.key_expr), "t": round(time.monotonic() - t0, 3),
          "encoding": str(s.encoding), "payload": s.payload.to_string()})
with zenoh.open(conf) as session:
    sub = declare_advanced_subscriber(session, key, on_sample,
        history=HistoryConfig(detect_late_publishers=True, max_samples=1),
        recovery=RecoveryConfig(heartbeat=True), subscriber_detection=True)
    emit({"ready": round(time.monotonic() - t0, 3)})
    time.sleep(seconds)
"""


DEPOT_SUBSCRIBER = r"""
import json, sys, threading, time, zenoh
from zenoh.ext import HistoryConfig, RecoveryConfig, declare_advanced_subscriber
config, key, history = sys.argv[1], sys.argv[2], sys.argv[3] == "history"
on_go = len(sys.argv) > 4 and sys.argv[4] == "on-go"
lock = threading.Lock()
t0 = time.monotonic()
def emit(record):
    with lock:
        sys.stdout.write(json.dumps(record) + "\n")
        sys.stdout.flush()
def on_sample(s):
    p = json.loads(s.payload.to_bytes())
    emit({"t": round(time.monotonic() - t0, 3), "key": str(s.key_expr),
          "vehicle_id": p.get("vehicle_id"), "ts": p.get("timestamp_unix_s"),
          "temp_c": p.get("temp_c"), "soc_pct": p.get("soc_pct"), "tick": p.get("tick")})
conf = zenoh.Config.from_file(config)
for attempt in range(100):  # a client fails at once while its router is not up yet
    try:
        session = zenoh.open(conf)
        break
    except zenoh.ZError:
        time.sleep(0.2)
with session:
    if on_go:  # the session is open: subscribe when told (a late joiner at a chosen tick)
        emit({"session": round(time.monotonic() - t0, 3)})
        sys.stdin.readline()
    sub = declare_advanced_subscriber(session, key, on_sample,
        history=HistoryConfig(detect_late_publishers=True, max_samples=60) if history else None,
        recovery=RecoveryConfig(heartbeat=True), subscriber_detection=True)
    sub.sample_miss_listener(lambda m: emit({"missed": m.nb}))
    emit({"ready": round(time.monotonic() - t0, 3)})
    time.sleep(600)
"""


def start_depot_subscriber(
    config: Path, key: str, history: bool = True, on_go: bool = False
) -> subprocess.Popen:
    """A depot client (plain eclipse-zenoh, the zenoh JSON5 `config`) subscribing to `key`
    with miss detection and (unless not `history`) the publishers' cached history; JSON
    lines on stdout ({"ready"}, {"t", "key", "vehicle_id", "ts", "temp_c", "soc_pct",
    "tick"}, {"missed"}); runs until terminated. `on_go`: it opens its session, says
    {"session"} and subscribes only when a line comes on its stdin, so that a late joiner
    joins when the test says, not a process start later (seconds, on a loaded machine)."""
    mode = "history" if history else "live"
    args = [sys.executable, "-c", DEPOT_SUBSCRIBER, str(config), key, mode]
    return subprocess.Popen([*args, "on-go"] if on_go else args, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


def account(lines: list[str]) -> tuple[list[int], int]:
    """The ticks a depot subscriber printed, and the samples it counted missed."""
    records = [json.loads(line) for line in lines if line.startswith("{")]
    ticks = [r["tick"] for r in records if "tick" in r]
    return ticks, sum(r["missed"] for r in records if "missed" in r)


class Lines:
    """Every line of a process's stream, read by a thread as it comes (waits are bounded)."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._cond = threading.Condition()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._cond:
                self.lines.append(line)
                self._cond.notify_all()

    def wait_for(self, needle: str, timeout_s: float, after: int = 0) -> int:
        """Wait for a line holding `needle` (from line `after` on); its index."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for k in range(after, len(self.lines)):
                    if needle in self.lines[k]:
                        return k
                after = len(self.lines)
                left = deadline - time.monotonic()
                assert left > 0, f"no {needle!r} in {timeout_s} s: {self.lines[-5:]}"
                self._cond.wait(left)

    def quiet(self, for_s: float, timeout_s: float) -> None:
        """Wait until no line came for `for_s` (what was on its way has arrived)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            n = len(self.lines)
            time.sleep(for_s)
            if len(self.lines) == n:
                return


def lines_until(stream, needle: str, timeout_s: float) -> list[str]:
    """Lines of `stream` up to the first holding `needle` (a thread reads: bounded)."""
    got: list[str] = []
    found = threading.Event()

    def read() -> None:
        for line in stream:
            got.append(line)
            if needle in line:
                found.set()
                return

    threading.Thread(target=read, daemon=True).start()
    assert found.wait(timeout_s), f"no {needle!r} in {timeout_s} s: {got}"
    return got


def start_subscriber(endpoint: str, key: str, seconds: float) -> subprocess.Popen:
    """A separate process subscribing with plain eclipse-zenoh; JSON lines on stdout."""
    return subprocess.Popen(
        [sys.executable, "-c", SUBSCRIBER, endpoint, key, str(seconds)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def read_subscriber(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[float, list[dict]]:
    """(when it was ready, the samples it printed), after it exits."""
    out, err = proc.communicate(timeout=timeout)
    lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    ready = next((d["ready"] for d in lines if "ready" in d), float("nan"))
    samples = [d for d in lines if "payload" in d]
    assert proc.returncode == 0, err
    return ready, samples
