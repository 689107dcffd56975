"""`packtherm replay LOG`: put a CAN log onto a bus at its recorded pace, as `canplayer` does.

For demos and tests: `packtherm replay drive.log --interface socketcan --channel vcan0`
while the service (or `packtherm decode --interface ...`) reads vcan0. Any format
python-can reads; `--speed N` plays N times faster, `--fast` as fast as the bus takes
frames, `--loop` starts over at the end until Ctrl-C. Error frames in the log are not
sent (a raw socket cannot send them); a frame the bus refuses is counted and skipped.
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass

import can

from packtherm.drivers.can_source import SourceError
from packtherm.drivers.log_source import LogSource
from packtherm.service.errors import UserError

log = logging.getLogger("packtherm.can")


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument(
        "log", help="CAN log file (candump .log, .asc, .blf, ...; .mf4 needs packtherm[mf4])"
    )
    p.add_argument("--interface", required=True, help="python-can interface (socketcan, ...)")
    p.add_argument("--channel", required=True, help="bus channel (vcan0, can0, ...)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--fast", action="store_true", help="ignore timestamps, send at once")
    p.add_argument("--loop", action="store_true", help="start over at the end (until Ctrl-C)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.speed > 0:
        raise UserError(f"--speed must be > 0, got {args.speed!r}")
    try:
        source = LogSource(
            args.log,
            speed=None if args.fast else args.speed,
            repeat=args.loop,
            warn_unreadable=False,  # said below
        )
    except SourceError as exc:
        raise UserError(str(exc)) from None
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel)
    except (can.CanError, OSError, ValueError) as exc:
        raise UserError(f"cannot open {args.interface} {args.channel}: {exc}") from None
    stats = ReplayStats()
    try:
        with source, bus:
            replay(source, bus, stats)
    except KeyboardInterrupt:
        pass
    except SourceError as exc:  # --loop: the file went away or changed between passes
        raise UserError(str(exc)) from None
    print(
        f"replayed {stats.sent} frames onto {args.interface} {args.channel}"
        + (f", {stats.refused} refused by the bus" if stats.refused else "")
        + (f", {stats.error_frames} error frames not sent" if stats.error_frames else "")
        + (
            f", {source.unreadable} unreadable log entries (first {source.first_unreadable})"
            if source.unreadable
            else ""
        )
    )
    return 0 if stats.sent else 1


@dataclass
class ReplayStats:
    sent: int = 0
    refused: int = 0  # the bus raised on send
    error_frames: int = 0  # in the log, not sendable


def replay(frames: LogSource, bus: can.BusABC, stats: ReplayStats | None = None) -> ReplayStats:
    """Send every frame (counting into `stats`, so an interrupted replay still reports)."""
    stats = stats or ReplayStats()
    for _, msg in frames:
        if msg.is_error_frame:
            stats.error_frames += 1
            continue
        msg.channel = None  # socketcan would send to the logged channel name otherwise
        try:
            bus.send(msg, timeout=1.0)
            stats.sent += 1
        except can.CanError as exc:
            stats.refused += 1
            if stats.refused == 1:
                log.warning("bus refused a frame (%s); counting and going on", exc)
    return stats
