"""`kill -9` at random moments while `packtherm run` replays a log, restarted each time by a
supervisor loop (what systemd's Restart= does): the harness behind
tests/test_service_kill.py (a few kills) and bench/bench_faults.py (twenty).

The log plays as a bus would carry it: a player writes its lines into a FIFO at their
recorded pace (times `speed`), whether or not a service reads, so lines written while the
service is dead are lost (the downtime, recorded by their log time). The service reads the
FIFO as its `--log` (`--speed 0`: as the lines come), saves its state every tick, and a
depot subscriber (plain eclipse-zenoh) records every estimate and forecast it publishes
across all its lives.
"""

from __future__ import annotations

import gzip
import itertools
import json
import math
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from service_helpers import Lines, free_port, start_depot_subscriber

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]
SUBSCRIBER_CONF = """{mode: "peer", connect: {endpoints: ["%s"], retry: {period_init_ms: 100,
  period_max_ms: 300}}, listen: {endpoints: ["tcp/127.0.0.1:0"]},
  scouting: {multicast: {enabled: false}}}"""


class FifoPlayer(threading.Thread):
    """Lines of a candump log into a FIFO at their pace, from when the first reader opens it;
    dropped while nobody reads."""

    def __init__(self, lines: list[str], fifo: Path, speed: float) -> None:
        super().__init__(daemon=True)
        self.lines, self.fifo, self.speed = lines, fifo, speed
        self.dropped: list[float] = []  # log times of the lines nobody read
        self.written = 0
        self.at_s = math.nan  # log time of the line written last

    def run(self) -> None:
        fd: int | None = os.open(self.fifo, os.O_WRONLY)  # the bus starts with the first reader
        t0 = time.monotonic()
        first = float(self.lines[0][1 : self.lines[0].index(")")])
        for line in self.lines:
            ts = float(line[1 : line.index(")")])
            wait = t0 + (ts - first) / self.speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if fd is None and (fd := self._open_if_read()) is None:
                self.dropped.append(ts)
                continue
            try:
                os.write(fd, line.encode())
                self.written += 1
                self.at_s = ts
            except BrokenPipeError:  # the service died
                os.close(fd)
                fd = None
                self.dropped.append(ts)
        if fd is None:  # a service started after the log's end gets its end of file
            fd = self._open_when_read(timeout_s=120.0)
        if fd is not None:
            os.close(fd)

    def _open_if_read(self) -> int | None:
        """The FIFO opened for (blocking) writes if a reader has it open, else None."""
        try:
            fd = os.open(self.fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:
            return None
        os.set_blocking(fd, True)
        return fd

    def _open_when_read(self, timeout_s: float) -> int | None:
        """`_open_if_read`, tried until a reader comes or `timeout_s` has passed."""
        deadline = time.monotonic() + timeout_s
        while (fd := self._open_if_read()) is None and time.monotonic() < deadline:
            time.sleep(0.05)
        return fd


@dataclass
class Life:
    """One run of the service between two kills (or to the end of the log)."""

    started: float
    stderr: list[str] = field(default_factory=list)
    killed_at: float | None = None
    killed_log_s: float | None = None  # the log time the bus was at
    returncode: int | None = None


@dataclass
class Supervised:
    lives: list[Life]
    records: list[dict]  # what the subscriber printed
    missed: int  # what its miss detection counted
    dropped_s: list[float]  # log times of the lines the player dropped
    wall_s: float


def supervise(
    log_lines: list[str], work: Path, kills: int, speed: float, seed: int,
    alive_s: tuple[float, float] = (1.0, 3.0),
) -> Supervised:  # fmt: skip
    """Play `log_lines`, starting the service again each time it dies, killing it `kills`
    times, each after a random `alive_s` (uniform) of publishing; then let it reach the end."""
    rng = random.Random(seed)
    fifo = work / "bus.log"
    os.mkfifo(fifo)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = work / "subscriber.json5"
    conf.write_text(SUBSCRIBER_CONF % endpoint)
    sub = start_depot_subscriber(conf, "vehicle/bus-001/bms/thermal/*")
    heard = Lines(sub.stdout)
    heard.wait_for("ready", 60.0)
    env = {**os.environ, "PACKTHERM_STATE_SAVE_EVERY_S": "0.01"}  # a save every tick
    cmd = [*PACKTHERM, "run", "--log", str(fifo), "--speed", "0", "--listen", endpoint,
           "--state-dir", str(work / "state")]  # fmt: skip
    player = FifoPlayer(log_lines, fifo, speed)
    t0 = time.monotonic()
    player.start()
    lives: list[Life] = []
    proc: subprocess.Popen | None = None
    try:
        while True:
            if lives and not player.is_alive():
                raise AssertionError("the log ended before the service's last life started")
            life = Life(time.monotonic() - t0)
            lives.append(life)
            proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
            said = Lines(proc.stderr)
            if len(lives) <= kills:
                n = len(heard.lines)
                heard.wait_for('"tick"', 60.0, after=n)  # it publishes
                time.sleep(rng.uniform(*alive_s))
                if proc.poll() is None:
                    os.kill(proc.pid, signal.SIGKILL)
                    life.killed_at = time.monotonic() - t0
                    life.killed_log_s = player.at_s
            life.returncode = proc.wait(timeout=600)
            time.sleep(0.1)
            life.stderr = list(said.lines)
            if life.killed_at is None and life.returncode == 0:
                break
        player.join(timeout=600)
        heard.quiet(1.5, 20.0)
    finally:
        if proc is not None and proc.poll() is None:  # a check failed with a life running
            proc.kill()
            proc.wait(timeout=20)
        sub.terminate()
        sub.wait(timeout=20)
    records = [json.loads(line) for line in heard.lines if '"tick"' in line]
    missed = sum(json.loads(line)["missed"] for line in heard.lines if '"missed"' in line)
    return Supervised(lives, records, missed, player.dropped, time.monotonic() - t0)


def read_log_lines(path: Path, start_s: float, end_s: float) -> list[str]:
    """The candump lines of a (gzipped) log in [start_s, end_s) of its own time."""
    with gzip.open(path, "rt") as f:
        lines = f.readlines()
    t0 = float(lines[0][1 : lines[0].index(")")])
    return [x for x in lines if start_s <= float(x[1 : x.index(")")]) - t0 < end_s]


def reference_estimates(lines: list[str], work: Path) -> list[dict]:
    """The estimates of the same lines replayed in process without a kill."""
    from packtherm.service.onboard.config import load_config
    from packtherm.service.onboard.runner import Runner

    log = work / "reference.log"
    log.write_text("".join(lines))
    got: list[dict] = []

    class Sink:
        def put(self, kind: str, payload: dict) -> bool:
            if kind == "estimate" and payload["temp_c"] is not None:
                got.append(payload)
            return True

    Runner(load_config(env={}), Sink(), log_path=log, speed=0, save_state=False).run()
    return got


def _spans(times: list[float], gap_s: float = 2.0) -> list[tuple[float, float]]:
    """Runs of times no more than `gap_s` apart, as (first, last)."""
    spans: list[tuple[float, float]] = []
    for t in sorted(times):
        if spans and t - spans[-1][1] <= gap_s:
            spans[-1] = (spans[-1][0], t)
        else:
            spans.append((t, t))
    return spans


def analyse(s: Supervised, reference: list[dict]) -> dict:
    """The figures a kill run is judged by (see tests/test_service_kill.py); `reference`,
    the estimates of the same log without a kill, gives the largest change of one tick."""
    est = {r["tick"]: r for r in s.records if r["key"].endswith("/estimate")}
    stamps = [r["ts"] for r in s.records if r["key"].endswith("/forecast")]
    grid = sorted(set(stamps))
    downtime = _spans(s.dropped_s)
    kills = [life.killed_log_s for life in s.lives if life.killed_log_s is not None]
    holes, unexplained = [], []
    for a, b in itertools.pairwise(grid):
        if b - a > 1.0 + 1e-6:
            holes.append((a, b))
            # the missing seconds lie in a downtime: from where the bus was at the kill
            # (less the dead service's open window and latency) to the lines nobody read
            if not any(
                k - 2.0 <= a and b <= hi + 2.0 for k, (_, hi) in zip(kills, downtime, strict=False)
            ):
                unexplained.append((a, b))
    resumes = []
    for life in s.lives[1:]:
        text = "".join(life.stderr)
        m = re.search(r"resumed \(saved (\d+) s before the first tick, at tick (\d+)\)", text)
        if m is None:
            resumes.append({"resumed": False, "said": text[-300:]})
            continue
        gap, saved = int(m.group(1)), int(m.group(2))
        last = max((k for k in est if k < saved + gap), default=saved)
        item: dict = {"resumed": True, "gap_s": gap, "saved_tick": saved, "last_tick": last}
        first, at_saved, at_last = est.get(saved + gap), est.get(saved), est.get(last)
        if first is not None:  # the tick count goes on, and so does the estimate (a fresh
            # start has none at its first tick)
            item["first_estimate_c"] = first["temp_c"]
        if at_saved is not None and at_last is not None and at_last["temp_c"] is not None:
            # what the kill lost: the state of the ticks between the one saved and the last
            item["temp_lost_k"] = abs(at_last["temp_c"] - at_saved["temp_c"])
            item["soc_lost_pct"] = abs(at_last["soc_pct"] - at_saved["soc_pct"])
        resumes.append(item)
    steps = [(abs(b["temp_c"] - a["temp_c"]), abs(b["soc_pct"] - a["soc_pct"]))
             for a, b in itertools.pairwise(reference)]  # fmt: skip
    return {
        "kills": sum(1 for life in s.lives if life.killed_at is not None),
        "lives": len(s.lives),
        "forecasts": len(stamps),
        "duplicate_forecast_stamps": len(stamps) - len(grid),
        "missed_counted": s.missed,  # by the subscriber's miss detection, all kinds
        "holes": len(holes),
        "holes_outside_downtime": unexplained,
        "hole_starts_behind_kill_s": [
            round(k - a, 3) for k, (a, _) in zip(kills, holes, strict=False)
        ],
        "hole_ends_past_downtime_s": [  # > 0: forecasts not received after the restart
            round(b - hi, 3) for (_, b), (_, hi) in zip(holes, downtime, strict=False)
        ],
        "downtime_log_s": sum(hi - lo for lo, hi in downtime),
        "lines_dropped": len(s.dropped_s),
        "resumes": resumes,
        "max_tick_temp_change_k": max((s[0] for s in steps), default=0.0),
        "max_tick_soc_change_pct": max((s[1] for s in steps), default=0.0),
        "exit_codes": [life.returncode for life in s.lives],
        "wall_s": s.wall_s,
    }


def problems(got: dict, kills: int) -> list[str]:
    """What `analyse`'s figures of a run with `kills` kills break of the contract (empty when
    none): every life killed but the last, which reached the log's end with exit 0; each
    restart resumed the last tick's state (or the one before: SOC and temperature within
    one tick's change), never a fresh start; no duplicate forecast stamp; one hole a kill,
    each within its downtime."""
    found = []
    if got["exit_codes"] != [-9] * kills + [0]:
        found.append(f"exit codes {got['exit_codes']}")
    for r in got["resumes"]:
        if not r["resumed"]:
            found.append(f"not resumed: {r}")
        elif r["saved_tick"] < r["last_tick"] - 1:
            found.append(f"resumed an older state: {r}")
        elif r["temp_lost_k"] > got["max_tick_temp_change_k"]:
            found.append(f"temperature off by more than a tick's change: {r}")
        elif r["soc_lost_pct"] > got["max_tick_soc_change_pct"]:
            found.append(f"SOC off by more than a tick's change: {r}")
        elif "first_estimate_c" in r and r["first_estimate_c"] is None:
            # (the first sample of a restart can race the subscriber: then it is not there)
            found.append(f"a fresh start: {r}")
    if got["duplicate_forecast_stamps"]:
        found.append(f"{got['duplicate_forecast_stamps']} duplicate forecast stamps")
    if got["holes"] != kills or got["holes_outside_downtime"]:
        found.append(f"{got['holes']} holes, outside the downtime: {got['holes_outside_downtime']}")
    return found
