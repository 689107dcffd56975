"""`packtherm demo [--speed X] [--limit DEG_C] [--out DIR]`: the whole onboard chain on the
bundled data, offline, with no configuration.

The bundled candump log (a 25-minute aggressive city-bus trip with a terminus charge) is
replayed onto a python-can virtual bus with its recorded timestamps, X times faster than
real time (default 25: about a minute); the service reads that bus in this process on
the frames' clock, estimates, forecasts and advises every second, and publishes over a
Zenoh peer on loopback; a subscriber in the same process shows what a thermal-management
controller would see. At the end: a summary (ticks, forecasts published, the peak,
pre-cool events, the forecast error against the log's own later temperature) and a PNG
of the temperature, the forecasts and the pre-cool flags.

The demo's pre-cooling limit is 27 degC (this mild trip peaks at 27.2 degC during its
terminus charge, so the advice has something to do); the service's default is 35 degC.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import can
from tqdm import tqdm

from packtherm.deploy import DEFAULT_LOG, bundled
from packtherm.drivers.bus_source import BusSource
from packtherm.drivers.log_source import LogSource
from packtherm.drivers.zenoh_publisher import ZenohPublisher
from packtherm.drivers.zenoh_session import ZenohSettings
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber
from packtherm.models.forecast.precool import PrecoolSettings
from packtherm.service.commands.listen import HEADER, TableView
from packtherm.service.errors import UserError
from packtherm.service.offline.demo_report import DemoRecord, summarise, write_plot
from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner

DEMO_LIMIT_C = 27.0
SHOW_EVERY_S = 300  # one listen line per five minutes of the trip, and every pre-cool switch


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument("--speed", type=float, default=25.0, help="times real time (default 25)")
    p.add_argument("--limit", type=float, default=DEMO_LIMIT_C, metavar="DEG_C",
                   help=f"pre-cooling limit (default {DEMO_LIMIT_C:g}; the service's is 35)")  # fmt: skip
    p.add_argument("--out", default="out/demo", help="directory for demo.png (default out/demo)")
    p.set_defaults(func=run)


def _free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.speed) and 1.0 <= args.speed <= 1000.0):
        raise UserError(f"--speed must be within 1..1000, got {args.speed!r}")
    try:
        precool = PrecoolSettings(limit_c=args.limit)
    except ValueError as exc:
        raise UserError(f"--limit: {exc}") from None
    out = Path(args.out)
    made = [p for p in (out, *out.parents) if not p.exists()]  # what this run creates
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out: cannot create {out} ({exc.strerror})") from None
    try:
        return _demo(args, out, precool)
    except KeyboardInterrupt:
        for folder in made:  # innermost first; only what this run made and left empty
            if not any(folder.iterdir()):
                folder.rmdir()
        print("packtherm demo: interrupted; no plot written", file=sys.stderr)
        return 130


def _demo(args: argparse.Namespace, out: Path, precool: PrecoolSettings) -> int:
    channel = f"packtherm-demo-{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{_free_loopback_port()}"
    config = load_config(overrides={"can.interface": "virtual", "can.channel": channel})
    config = replace(config, precool=precool, zenoh=ZenohSettings(listen=(endpoint,)))
    log_path = bundled(DEFAULT_LOG)
    duration_s = _duration_s(log_path)
    record = DemoRecord()
    bar = tqdm(total=int(duration_s), unit=" s", desc="demo", file=sys.stderr,
               disable=not sys.stderr.isatty(), leave=False)  # fmt: skip
    view = TableView(_TqdmOut(bar))

    def on_tick(result) -> None:
        record.add(result)
        bar.update(1)

    source = BusSource("virtual", channel, idle_stop_s=3.0)
    publisher = ZenohPublisher(config.zenoh, config.vehicle_id)
    runner = Runner(config, publisher, frame_source=source, on_tick=on_tick, save_state=False)
    print(f"packtherm demo: {log_path.name} ({duration_s / 60:.0f} min) at {args.speed:g}x on a "
          f"virtual CAN bus; Zenoh peer on {endpoint}; pre-cool limit {args.limit:g} degC")  # fmt: skip
    with publisher, ZenohSubscriber(ZenohSettings(connect=(endpoint,), listen=()), "*") as sub:
        shown = _Shown(view, record)
        pump = threading.Thread(target=shown.pump, args=(sub,), daemon=True)
        pump.start()
        print(HEADER)
        player = threading.Thread(target=_replay, args=(log_path, channel, args.speed), daemon=True)
        player.start()
        t0 = time.monotonic()
        runner.run()
        player.join(timeout=5.0)
        time.sleep(0.5)  # the last payloads reach the subscriber
        shown.stop = True
        pump.join(timeout=2.0)
    bar.close()
    wall = time.monotonic() - t0
    png = out / "demo.png"
    write_plot(record, config.precool.limit_c, png)
    for line in summarise(record, runner, wall, sub.missed, png):
        print(line)
    return 0


def _duration_s(path: Path) -> float:
    stamps = [msg.timestamp for msg in can.LogReader(str(path))]
    return float(stamps[-1] - stamps[0]) if stamps else 0.0


def _replay(path: Path, channel: str, speed: float) -> None:
    """The log onto the virtual bus with its recorded timestamps, paced `speed` x."""
    with (
        LogSource(path, speed=speed) as frames,
        can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as bus,
    ):
        time.sleep(0.5)  # the service's reader is on the bus
        for _, msg in frames:
            bus.send(msg)


class _Shown:
    """Prints the listen view for one tick a minute and for every pre-cool switch."""

    def __init__(self, view: TableView, record: DemoRecord) -> None:
        self.view = view
        self.record = record
        self.stop = False
        self.last_shown = -math.inf

    def pump(self, sub: ZenohSubscriber) -> None:
        import queue

        while not self.stop:
            try:
                got = sub.queue.get(timeout=0.2)
            except queue.Empty:
                continue
            kind = got.key.rsplit("/", 1)[-1]
            self.record.received[kind] = self.record.received.get(kind, 0) + 1
            if kind == "precool":
                switched = bool(got.payload.get("changed"))
                self.view.update(kind, got.payload)
                if switched:
                    self.last_shown = -math.inf  # show the next forecast line
            elif kind == "forecast":
                t = float(got.payload["timestamp_unix_s"])
                if t - self.last_shown >= SHOW_EVERY_S:
                    self.last_shown = t
                    self.view.update(kind, got.payload)


class _TqdmOut:
    """A text stream that writes above the progress bar."""

    def __init__(self, bar: tqdm) -> None:
        self.bar = bar

    def write(self, text: str) -> None:
        for line in text.splitlines():
            self.bar.write(line)

    def flush(self) -> None:
        pass
