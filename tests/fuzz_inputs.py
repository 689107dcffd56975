"""Hostile CAN input for the fuzz tests (tests/test_fuzz_service.py) and the 10-minute fuzz
bench (bench/bench_fuzz.py): candump logs and frames mutated from the bundled drive, seeded.

A fuzzed log mixes the drive's own lines with random bytes, truncated and oversized lines,
wrong data lengths, extreme payloads, CAN FD, remote and error frames, extended and
out-of-range identifiers, timestamps that are garbage (NaN, infinite, 1e300, negative) or
go back (a step of seconds to days, for a few lines or for good). Fuzzed frames are the
same as `can.Message` objects, the way a driver could hand them over.

`run_fuzzed_log` and `run_fuzzed_frames` put one seed of each through the whole service
(a `Runner`, every payload checked by a `CheckingSink`), for the tests and the bench alike.
"""

from __future__ import annotations

import gzip
import json
import math
import random
import re
from collections.abc import Callable, Iterator
from pathlib import Path

import can
from service_helpers import check_payload

from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner

MAPPED_IDS = (0x0C0, 0x1A0, 0x3A0, 0x3A1, 0x3A2, 0x3B0)  # the bundled DBC's, and neighbours


def drive_lines(path: Path, seconds: float = 1e9) -> list[str]:
    """The candump lines of a (gzipped) log's first `seconds`."""
    with gzip.open(path, "rt") as f:
        lines = f.readlines()
    t0 = float(lines[0][1 : lines[0].index(")")])
    return [x for x in lines if float(x[1 : x.index(")")]) - t0 < seconds]


def _hex(rng: random.Random, n: int) -> str:
    return "".join(rng.choice("0123456789ABCDEF") for _ in range(n))


def _stamp(rng: random.Random, ts: float) -> str:
    return rng.choice(
        ["nan", "inf", "-inf", "1e300", "-5", "0", "9e10", f"{ts - rng.uniform(1, 86400):.6f}",
         f"{ts + rng.uniform(1, 600):.6f}", "1700000000.0.0", "", "()"]
    )  # fmt: skip


def mutate_line(rng: random.Random, line: str) -> str:
    """One candump line made hostile in one of many ways."""
    ts_text, _, rest = line.partition(")")
    ts = float(ts_text[1:])
    chan, _, frame = rest.strip().partition(" ")
    can_id, _, data = frame.partition("#")
    data = data.split()[0] if data else ""
    kind = rng.randrange(14)
    if kind == 0:  # random bytes (decoded with errors replaced: any byte value)
        return "".join(chr(rng.randrange(256)) for _ in range(rng.randrange(1, 80))) + "\n"
    if kind == 1:  # truncated anywhere
        return line[: rng.randrange(len(line))].rstrip("\n") + "\n"
    if kind == 2:  # oversized payload
        return f"({ts:.6f}) {chan} {can_id}#{_hex(rng, 2 * rng.randrange(9, 200))}\n"
    if kind == 3:  # wrong length for the DBC (shorter or longer than 8)
        return f"({ts:.6f}) {chan} {can_id}#{_hex(rng, 2 * rng.choice([0, 1, 3, 7, 9]))}\n"
    if kind == 4:  # extreme payloads: all ones, all zeros, random
        payload = rng.choice(["FF" * 8, "00" * 8, _hex(rng, 16), "7F" + "FF" * 7])
        return f"({ts:.6f}) {chan} {rng.choice(MAPPED_IDS):03X}#{payload}\n"
    if kind == 5:  # garbage timestamp
        return f"({_stamp(rng, ts)}) {chan} {can_id}#{data}\n"
    if kind == 6:  # CAN FD, up to 64 bytes, odd flags
        return f"({ts:.6f}) {chan} {can_id}##{rng.randrange(16):X}{_hex(rng, 2 * rng.choice([8, 12, 64]))}\n"
    if kind == 7:  # remote frame, with or without a length
        return f"({ts:.6f}) {chan} {can_id}#R{rng.choice(['', '8', '0', 'x'])}\n"
    if kind == 8:  # error frame (CAN_ERR_FLAG | bus error)
        return f"({ts:.6f}) {chan} {0x20000080 | rng.randrange(256):08X}#{_hex(rng, 16)}\n"
    if kind == 9:  # extended or out-of-range identifiers
        return f"({ts:.6f}) {chan} {rng.choice(['1FFFFFFF', 'FFFFFFFF', '00000' + can_id, 'XYZ'])}#{data}\n"
    if kind == 10:  # fields missing or extra
        return rng.choice(
            [
                f"({ts:.6f}) {chan}\n",
                f"({ts:.6f})\n",
                f"{line.strip()} x y z\n",
                f"{chan} {frame}\n",
            ]
        )
    if kind == 11:  # an odd number of hex digits, non-hex digits
        return f"({ts:.6f}) {chan} {can_id}#{data[:-1]}{rng.choice('G-z ')}\n"
    if kind == 12:  # a very long line
        return f"({ts:.6f}) {chan} {can_id}#{'A' * rng.randrange(1000, 100000)}\n"
    return "\n" * rng.randrange(1, 3)  # blank lines (skipped, not counted as entries)


def fuzzed_log(rng: random.Random, lines: list[str], rate: float = 0.1) -> Iterator[str]:
    """The drive's lines with `rate` of them mutated or inserted, and the clock sent back
    now and then (a few lines in a row, or for good)."""
    back = 0.0
    for line in lines:
        if back and rng.random() < 0.02:
            back = 0.0
        if rng.random() < 0.002:  # the clock steps back: seconds to a day
            back = rng.choice([2.0, 30.0, 3600.0, 86400.0])
        if back:
            ts_text, _, rest = line.partition(")")
            line = f"({float(ts_text[1:]) - back:.6f}){rest}"
        r = rng.random()
        if r < rate / 2:
            yield mutate_line(rng, line)
        elif r < rate:
            yield line
            yield mutate_line(rng, line)
        else:
            yield line


def write_fuzzed_log(rng: random.Random, lines: list[str], out: Path, rate: float = 0.1) -> dict:
    """A fuzzed candump log at `out`; how many lines (and non-blank ones) it holds."""
    text = "".join(fuzzed_log(rng, lines, rate))
    out.write_bytes(text.encode("utf-8"))
    split = re.split(r"\r\n|\r|\n", text)  # the lines a text-mode reader sees
    if split and split[-1] == "":
        split = split[:-1]
    return {"lines": len(split), "entries": sum(1 for x in split if x.strip())}


def fuzzed_frames(
    rng: random.Random, frames: list[can.Message], rate: float = 0.2
) -> Iterator[can.Message]:
    """Frames of a drive, with `rate` of them replaced or joined by hostile ones."""
    t = frames[0].timestamp
    makers: list[Callable[[float], can.Message]] = [
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.choice(MAPPED_IDS),
                               data=bytes(rng.randrange(256) for _ in range(rng.randrange(0, 9))),
                               is_extended_id=False, check=False),
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.randrange(2**29),
                               data=bytes(rng.randrange(256) for _ in range(8)), is_extended_id=True),
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.choice(MAPPED_IDS), is_fd=True,
                               data=bytes(rng.randrange(256) for _ in range(64)), check=False),
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.choice(MAPPED_IDS),
                               is_remote_frame=True, dlc=rng.randrange(16), check=False),
        lambda ts: can.Message(timestamp=ts, is_error_frame=True, arbitration_id=0x40),
        lambda ts: can.Message(timestamp=rng.choice([math.nan, math.inf, -math.inf, 1e300, -1.0, 0.0]),
                               arbitration_id=rng.choice(MAPPED_IDS), data=b"\0" * 8),
        lambda ts: can.Message(timestamp=ts - rng.uniform(0.5, 86400), arbitration_id=rng.choice(MAPPED_IDS),
                               data=bytes(rng.randrange(256) for _ in range(8))),
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.choice(MAPPED_IDS), data=b"\xff" * 8),
        lambda ts: can.Message(timestamp=ts, arbitration_id=rng.choice(MAPPED_IDS),
                               data=bytes(rng.randrange(256) for _ in range(rng.randrange(9, 300))), check=False),
    ]  # fmt: skip
    for m in frames:
        t = m.timestamp
        if rng.random() < rate:
            yield rng.choice(makers)(t)
            if rng.random() < 0.5:
                continue
        yield m


class FrameSource:
    """An iterable of frames as a `CanSource` (the runner's `frame_source`)."""

    def __init__(self, frames: Iterator[can.Message]) -> None:
        self.frames = frames
        self.given = 0
        self._closed = False

    def __iter__(self) -> Iterator[tuple[float, can.Message]]:
        for m in self.frames:
            if self._closed:
                return
            self.given += 1
            yield m.timestamp, m

    def close(self) -> None:
        self._closed = True

    def counters(self) -> dict:
        return {"frames_given": self.given}

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
    """Frames seen = frames used + frames rejected by reason."""
    return can_health["frames_seen"] == can_health["frames_used"] + sum(
        can_health["rejected"].values()
    )


def run_fuzzed_log(seed: int, lines: list[str], log: Path, rate: float = 0.2) -> dict:
    """`lines` fuzzed (seed `seed`) into `log` and replayed unpaced through the service:
    what the log held (`made`), the last health, the payload counts."""
    made = write_fuzzed_log(random.Random(seed), lines, log, rate)
    sink = CheckingSink()
    runner = Runner(load_config(env={}), sink, log_path=log, speed=0, save_state=False)
    runner.run()
    health = runner.health()
    check_payload("health", {**sink.last["health"], **health})
    return {"made": made, "health": health, "count": sink.count}


def run_fuzzed_frames(seed: int, frames: list[can.Message], rate: float = 0.2) -> dict:
    """`frames` fuzzed (seed `seed`) and handed to the service as a driver would: how many
    were given, the last health, the payload counts."""
    source = FrameSource(fuzzed_frames(random.Random(seed), frames, rate))
    sink = CheckingSink()
    runner = Runner(load_config(env={}), sink, frame_source=source, save_state=False)
    runner.run()
    return {"given": source.given, "health": runner.health(), "count": sink.count}
