"""A saturated bus for the load test (tests/test_service_load.py) and bench
(bench/bench_bus_load.py): the bundled drive's frames at their own pace, stamped on the
wall clock as a bus would, buried in unrelated traffic up to `fps` frames a second in all
(about 500 kbit/s at 4,000 frames/s of 8 bytes), on a python-can virtual bus.

The unrelated frames carry identifiers the service's DBC does not map (the service's
`can_filters` must drop them before decoding); the sender counts what it sent of each,
and its own CPU time, so a run can say how much of the process the service used.

`saturate` runs a live service (a `Runner` on the virtual bus, in a thread) through such a
bus, the same way for the short test and the ten-minute bench; `drive` is its core for any
sender (tests/bus_load_vm.py: can-utils `canplayer` on the VM's vcan0). `fan_out` is the other
load: a replay publishing to ten subscribers and a late joiner on loopback, in a process of
their own (the test, and bench/bench_subscribers.py with the tick times kept).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import can

from packtherm.drivers.zenoh_publisher import ZenohPublisher
from packtherm.service.onboard.config import ServiceConfig
from packtherm.service.onboard.runner import PayloadSink, Runner, RunStats

BATCH_S = 0.01  # frames are sent in batches, every 10 ms
SUBSCRIBER_HOST = Path(__file__).with_name("subscriber_host.py")


def filler_pool(rng: random.Random, mapped_ids: set[int], n: int = 512) -> list[can.Message]:
    """`n` 8-byte frames of random standard identifiers the service does not map."""
    pool = []
    while len(pool) < n:
        arb = rng.randrange(0x800)
        if arb not in mapped_ids:
            data = bytes(rng.randrange(256) for _ in range(8))
            pool.append(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
    return pool


class Sender(Protocol):
    """What `drive` needs of a sender: start and join it, what it sent, its CPU."""

    seconds: float
    mapped_sent: int
    unrelated_sent: int
    cpu_s: float  # the sender's CPU time while sending
    wall_s: float  # its time sending

    @property
    def in_process_cpu_s(self) -> float:
        """The part of `cpu_s` spent in the service's own process (0 for a process apart)."""
        ...

    def start(self) -> None: ...
    def join(self, timeout: float | None = None) -> None: ...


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

    @property
    def in_process_cpu_s(self) -> float:
        """A thread of the service's process: its CPU time is the sender's own."""
        return self.cpu_s

    def run(self) -> None:
        filler = filler_pool(self.rng, self.mapped_ids)  # re-stamped when sent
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


@dataclass
class Saturated:
    """What a saturated run saw: the sender, the service's CAN counters and ticks."""

    sender: Sender
    counters: dict
    ticks: int
    overruns: int  # ticks that started half a second late or more
    wall_s: float  # from the sender's start to the service's stop
    cpu_s: float  # the service process's CPU time over that span, less the sender's own

    @property
    def cpu_share(self) -> float:
        """The service's share of one core while the bus was saturated."""
        return self.cpu_s / self.wall_s


def mapped_ids(runner: Runner) -> set[int]:
    """The identifiers `runner`'s decoder maps (its bus filters pass exactly these)."""
    return {f["can_id"] for f in runner.decoder.can_filters()}


def saturate(config: ServiceConfig, sink: PayloadSink, log: Path, fps: float,
             seconds: float) -> Saturated:  # fmt: skip
    """A live service on `config`'s virtual bus while `log`'s frames and filler to `fps`
    are sent for `seconds`; stopped once the last frames are read and ticked."""
    runner = Runner(config, sink, save_state=False)
    channel = config.can.channel or "vcan0"
    frames = list(can.LogReader(str(log)))
    return drive(runner, SaturatedSender(channel, frames, mapped_ids(runner), fps, seconds))


def drive(runner: Runner, sender: Sender, open_timeout_s: float = 60.0) -> Saturated:
    """`runner` live (in a thread) while `sender` sends, started once the service's bus is
    open; the service stopped once the last frames are read and ticked."""
    thread = threading.Thread(target=runner.run)
    thread.start()
    deadline = time.monotonic() + open_timeout_s
    while not runner.health()["can"].get("bus_connected"):  # frames before it are lost
        if time.monotonic() > deadline or not thread.is_alive():
            runner.stop()
            raise RuntimeError("the service's bus did not open")
        time.sleep(0.05)
    t0, cpu0 = time.monotonic(), sum(os.times()[:2])
    sender.start()
    sender.join(timeout=sender.seconds + 30)
    time.sleep(1.5)  # the last frames are read and ticked
    runner.stop()
    thread.join(timeout=10)
    wall, cpu = time.monotonic() - t0, sum(os.times()[:2]) - cpu0
    return Saturated(sender, runner.decoder.counters(), runner.stats.ticks,
                     runner.stats.overruns, wall, cpu - sender.in_process_cpu_s)  # fmt: skip


def figures(run: Saturated, ticks: list[int]) -> dict[str, Any]:
    """The run's figures as bench/bench_bus_load.py reports them; `ticks`: the published
    estimates' tick numbers."""
    s, c = run.sender, run.counters
    sent = s.mapped_sent + s.unrelated_sent
    return {
        "seconds": s.wall_s,
        "frames_sent": sent,
        "mapped_sent": s.mapped_sent,
        "unrelated_sent": s.unrelated_sent,
        "frames_per_s": sent / s.wall_s,
        "frames_seen": c["frames_seen"],
        "frames_used": c["frames_used"],
        "mapped_lost": s.mapped_sent - c["frames_used"],
        "ticks": run.ticks,
        "tick_overruns": run.overruns,
        "estimates_published": len(ticks),
        "ticks_in_order": ticks == list(range(1, len(ticks) + 1)),
        "service_cpu_s": run.cpu_s,
        "service_cpu_share": run.cpu_share,
        "sender_cpu_share": s.cpu_s / s.wall_s,
    }


@dataclass
class FannedOut:
    """What a replay published and what each subscriber (the late joiner last) got."""

    published: list[int]  # the ticks with forecasts
    got: list[list[int]]  # the forecast ticks each subscriber received, as received
    missed: int  # all subscribers' miss detection, summed
    stats: RunStats


def fan_out(config: ServiceConfig, log: Path, speed: float, subscribers: int = 10,
            late_tick: int | None = 30, keep_tick_times: bool = False) -> FannedOut:  # fmt: skip
    """`log` replayed at `speed` into a Zenoh peer listening on `config.zenoh.listen[0]`,
    `subscribers` (in another process, tests/subscriber_host.py) connected before the first
    tick and one more at tick `late_tick` (none if None)."""
    host = subprocess.Popen([sys.executable, str(SUBSCRIBER_HOST), config.zenoh.listen[0],
                             str(subscribers)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    assert host.stdin is not None and host.stdout is not None
    try:
        with ZenohPublisher(config.zenoh, config.vehicle_id) as publisher:
            if host.stdout.readline().strip() != "ready":
                raise RuntimeError("the subscriber host did not start")
            published: list[int] = []

            def on_tick(result) -> None:
                if result.forecasts:
                    published.append(result.tick)
                if result.tick == late_tick:
                    host.stdin.write("late\n")
                    host.stdin.flush()

            runner = Runner(config, publisher, log_path=log, speed=speed, save_state=False,
                            on_tick=on_tick, keep_tick_times=keep_tick_times)  # fmt: skip
            runner.run()
            host.stdin.write("report\n")
            host.stdin.flush()
            report = json.loads(host.stdout.readline())
    finally:
        host.stdin.close()  # at its end of input the host reports, closes and exits
        try:
            host.wait(timeout=30)
        except subprocess.TimeoutExpired:
            host.kill()
            host.wait()
    return FannedOut(published, report["got"], report["missed"], runner.stats)
