"""`packtherm listen [--vehicle ID] [--key KIND ...] [--json] [zenoh flags]`: a subscriber's
view of the service, what a thermal-management engineer runs first.

One line per forecast: the time, the temperature now, in 60 s and in 120 s, the forecast
peak and when, and whether pre-cooling is recommended (with the cooling power that would
hold the limit). `--json` prints every payload received instead, one JSON object per line
(`--key` chooses the kinds: estimate, forecast, precool, health). By default it connects,
as a peer, to the service's default endpoint on this machine (tcp/127.0.0.1:7447).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import queue
import sys
import time
from typing import Any, Protocol, TextIO

from packtherm.drivers.zenoh_publisher import KINDS
from packtherm.drivers.zenoh_session import (
    ANY_LOOPBACK_PORT,
    QUICK_RECONNECT,
    SERVICE_ENDPOINT,
    ZenohConfigError,
    ZenohSettings,
    add_zenoh_arguments,
    settings_from_args,
)
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber
from packtherm.service.errors import UserError

HEADER = "time      vehicle       T now  T+60s  T+120s   peak (in)   pre-cool"


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument("--vehicle", default="*", help="vehicle id (default: all, '*')")
    p.add_argument("--key", action="append", choices=KINDS,
                   help="with --json: the payload kinds to print (repeatable; default all)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print each payload as one JSON line")
    p.add_argument("--seconds", type=float, help="stop after this long (default: Ctrl-C)")
    p.add_argument("--count", type=int, help="stop after this many lines")
    add_zenoh_arguments(p)
    p.set_defaults(func=run)


def subscriber_settings(args: argparse.Namespace) -> ZenohSettings:
    defaults = ZenohSettings(
        connect=(SERVICE_ENDPOINT,), default_listen=(ANY_LOOPBACK_PORT,), extra=QUICK_RECONNECT
    )
    try:
        return settings_from_args(args, defaults)
    except ZenohConfigError as exc:
        raise UserError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    for name in ("seconds", "count"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise UserError(f"--{name} must be > 0, got {value!r}")
    settings = subscriber_settings(args)
    kinds = set(args.key or KINDS) if args.json else {"forecast", "precool"}
    view = TableView(sys.stdout)
    status = Status(", ".join(settings.connect) or "the zenoh network", sys.stderr)
    deadline = None if args.seconds is None else time.monotonic() + args.seconds
    lines = 0
    try:
        with ZenohSubscriber(settings, args.vehicle) as sub:
            if not args.json:
                print(HEADER, flush=True)
            while args.count is None or lines < args.count:
                timeout = 0.5 if deadline is None else min(0.5, deadline - time.monotonic())
                if timeout <= 0:
                    break
                try:
                    got = sub.queue.get(timeout=timeout)
                except queue.Empty:
                    status.idle(sub.missed)
                    continue
                status.heard(sub.missed)
                kind = got.key.rsplit("/", 1)[-1]
                if kind == "forecast":
                    status.tick(str(got.payload.get("vehicle_id")), got.payload.get("tick"))
                if kind not in kinds:
                    continue
                if args.json:
                    print(json.dumps(got.payload, separators=(",", ":")), flush=True)
                    lines += 1
                else:
                    lines += view.update(kind, got.payload)
            status.heard(sub.missed)
    except ZenohConfigError as exc:
        raise UserError(str(exc)) from None
    except KeyboardInterrupt:
        pass
    status.summary(lines, "lines" if args.json else "forecasts")
    return 0


class Status:
    """What the listener says on stderr besides the payloads: that it is waiting (nothing
    heard yet, or nothing for a while), the samples zenoh's miss detection counted as
    lost, and a summary at the end."""

    FIRST_WAIT_S = 2.0
    REPEAT_WAIT_S = 10.0

    def __init__(self, endpoint: str, out: TextIO, clock=time.monotonic) -> None:
        self.endpoint = endpoint
        self.out = out
        self.clock = clock
        self.last_heard = clock()
        self.next_say = self.last_heard + self.FIRST_WAIT_S
        self.missed_shown = 0
        self.last_tick: dict[str, int] = {}  # per vehicle, of its forecasts

    def tick(self, vehicle: str, tick: object) -> None:
        """Say which of a vehicle's forecast ticks never came (before this listener joined,
        or lost beyond what zenoh recovered); a service that restarted counts afresh."""
        if not isinstance(tick, int):
            return
        before = self.last_tick.get(vehicle, 0)
        if tick > before + 1:
            span = f"tick {before + 1}" if tick == before + 2 else f"ticks {before + 1}-{tick - 1}"
            when = "before this listener heard it" if before == 0 else "lost"
            self._say(f"{vehicle}: forecast {span} not received ({when})")
        self.last_tick[vehicle] = tick

    def idle(self, missed: int) -> None:
        self._misses(missed)
        now = self.clock()
        if now >= self.next_say:
            quiet = now - self.last_heard
            self._say(f"waiting for {self.endpoint} (nothing received for {quiet:.0f} s)")
            self.next_say = now + self.REPEAT_WAIT_S

    def heard(self, missed: int) -> None:
        self.last_heard = self.clock()
        self.next_say = self.last_heard + self.REPEAT_WAIT_S
        self._misses(missed)

    def _misses(self, missed: int) -> None:
        if missed > self.missed_shown:
            self._say(
                f"missed {missed - self.missed_shown} sample(s) (zenoh's miss detection; "
                f"{missed} in all)"
            )
            self.missed_shown = missed

    def summary(self, lines: int, what: str) -> None:
        self._say(f"{lines} {what} shown, {self.missed_shown} sample(s) missed")

    def _say(self, text: str) -> None:
        print(f"packtherm listen: {text}", file=self.out, flush=True)


class TextOut(Protocol):
    """Where the table's lines go: a text stream, or one that writes above a progress bar."""

    def write(self, text: str, /) -> object: ...
    def flush(self) -> object: ...


class TableView:
    """Joins each vehicle's forecast with its latest advice into one line per forecast."""

    def __init__(self, out: TextOut) -> None:
        self.out = out
        self.advice: dict[str, dict[str, Any]] = {}

    def update(self, kind: str, payload: dict[str, Any]) -> int:
        """Take a payload; the number of lines printed (0 or 1)."""
        vehicle = str(payload.get("vehicle_id", "?"))
        if kind == "precool":
            self.advice[vehicle] = payload
            return 0
        if kind != "forecast" or not payload.get("scenarios"):
            return 0
        self.out.write(format_line(payload, self.advice.get(vehicle)) + "\n")
        self.out.flush()
        return 1


def format_line(forecast: dict[str, Any], advice: dict[str, Any] | None) -> str:
    """One table line (HEADER's columns) for a forecast payload and the latest advice."""
    first = forecast["scenarios"][0]
    temps = first["temps_c"]
    at = lambda s: temps[min(s, len(temps)) - 1]  # noqa: E731
    when = dt.datetime.fromtimestamp(forecast["timestamp_unix_s"]).strftime("%H:%M:%S")
    now = forecast.get("temp_now_c")
    now_text = f"{now:6.2f}" if isinstance(now, int | float) else "     -"
    cool = "-"
    if advice is not None:
        cool = "YES" if advice.get("recommend") else "no"
        if advice.get("recommend"):
            cool += f" {advice.get('cooling_power_w', 0) / 1000:.1f} kW"
    return (
        f"{when}  {forecast['vehicle_id'][:12]:<12} {now_text} {at(60):6.2f} {at(120):7.2f}"
        f"  {first['peak_c']:6.2f} ({first['peak_in_s']:3d} s)  {cool}"
    )
