"""A saturated bus for the load test (tests/test_service_load.py) and bench
(bench/bench_bus_load.py): the bundled drive's frames at their own pace, stamped on the
wall clock as a bus would, buried in unrelated traffic up to `fps` frames a second in all
(about 500 kbit/s at 4,000 frames/s of 8 bytes), on a python-can virtual bus.

The unrelated frames carry identifiers the service's DBC does not map (the service's
`can_filters` must drop them before decoding); the sender counts what it sent of each,
and its own CPU time, so a run can say how much of the process the service used.
"""

from __future__ import annotations

import random
import threading
import time

import can

BATCH_S = 0.01  # frames are sent in batches, every 10 ms


class SaturatedSender(threading.Thread):
    """Sends `frames` (a recorded drive, in order) at their pace and filler to `fps`."""

    def __init__(self, channel: str, frames: list[can.Message], mapped_ids: set[int],
                 fps: float = 4000.0, seconds: float = 10.0, seed: int = 1) -> None:  # fmt: skip
        super().__init__(daemon=True)
        self.channel, self.frames, self.fps, self.seconds = channel, frames, fps, seconds
        self.mapped_ids = mapped_ids
        self.rng = random.Random(seed)
        self.mapped_sent = 0
        self.unrelated_sent = 0
        self.cpu_s = 0.0
        self.wall_s = 0.0
        self.started = threading.Event()

    def _filler(self, ts: float) -> can.Message:
        while True:
            arb = self.rng.randrange(0x800)
            if arb not in self.mapped_ids:
                data = bytes(self.rng.randrange(256) for _ in range(8))
                return can.Message(
                    timestamp=ts, arbitration_id=arb, data=data, is_extended_id=False
                )

    def run(self) -> None:
        filler = [self._filler(0.0) for _ in range(512)]  # a pool, re-stamped when sent
        with can.Bus(interface="virtual", channel=self.channel, preserve_timestamps=True) as tx:
            t0, cpu0 = time.monotonic(), time.thread_time()
            f0 = self.frames[0].timestamp
            k = n = 0
            self.started.set()
            while (now := time.monotonic() - t0) < self.seconds:
                while k < len(self.frames) and self.frames[k].timestamp - f0 <= now:
                    m = self.frames[k]
                    m.timestamp = time.time()
                    tx.send(m)
                    self.mapped_sent += 1
                    k += 1
                while n < self.fps * now - self.mapped_sent:  # the rest of the budget
                    m = filler[n % len(filler)]
                    m.timestamp = time.time()
                    tx.send(m)
                    self.unrelated_sent += 1
                    n += 1
                time.sleep(BATCH_S)
            self.cpu_s = time.thread_time() - cpu0
            self.wall_s = time.monotonic() - t0
