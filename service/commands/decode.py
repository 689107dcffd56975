"""`packtherm decode`: what packtherm sees on a bus, as 1 Hz drive-log samples and counters.

Reads a CAN log (any python-can format) as fast as possible, or a live bus
(`--interface/--channel`, or the config's bus when no LOG is given) for `--seconds N`,
decodes it with the config's DBC and signal map, samples at 1 Hz and writes the
drive-log CSV (columns whose input is not mapped, or not valid at that second, are
empty; `accel_mps2` is the backward difference of the speed, as in a drive log).
Prints frames seen, used, rejected by reason, values out of range, and stale periods, and
which inputs took their valid range from the DBC (no min/max in the config).
The quickest way to check a signal map for a new vehicle: run it on a candump of that
vehicle.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.drivers.bus_source import BusSource
from packtherm.drivers.can_decode import Decoder, load_dbc
from packtherm.drivers.can_source import CanSource, SourceError
from packtherm.drivers.csv_log import DRIVE_COLUMNS, write_drive_log
from packtherm.drivers.log_source import LogSource
from packtherm.drivers.signal_map import (
    CanConfig,
    SignalMapError,
    load_can_config,
)
from packtherm.models.numbers import significant
from packtherm.models.units import accel_from_speed_mps2
from packtherm.service.errors import UserError
from packtherm.service.onboard.sampler import Sample, Sampler, ingest


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument(
        "log",
        nargs="?",
        help="CAN log file (candump .log, .asc, .blf, ...; .mf4 needs packtherm[mf4])",
    )
    p.add_argument("--config", required=True, help="service config YAML (can + signals)")
    p.add_argument("--out", help="write the 1 Hz samples here (drive-log CSV)")
    p.add_argument("--interface", help="read a live bus with this python-can interface")
    p.add_argument("--channel", help="live bus channel (default: the config's)")
    p.add_argument("--seconds", type=float, help="live: stop after this long (default: Ctrl-C)")
    p.add_argument(
        "--idle-exit",
        type=float,
        metavar="S",
        help="live: stop once frames have come and then none for S seconds (a replay ended)",
    )
    p.add_argument(
        "--no-filter",
        action="store_true",
        help="live: receive every frame, not only the mapped IDs (to see what else is on the bus)",
    )
    p.add_argument("--json", action="store_true", help="print the counters as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except (SignalMapError, SourceError) as exc:
        raise UserError(str(exc)) from None


def _run(args: argparse.Namespace) -> int:
    if args.log and args.interface:
        raise UserError("give either a LOG file or --interface, not both")
    for flag in ("seconds", "idle_exit"):
        value = getattr(args, flag)
        if value is not None and args.log:
            raise UserError(f"--{flag.replace('_', '-')} is for a live bus, not a LOG file")
        if value is not None and not value > 0:
            raise UserError(f"--{flag.replace('_', '-')} must be > 0, got {value!r}")
    config = load_can_config(args.config)
    db = load_dbc(config.dbc_path)
    sampler = Sampler(config.signals, config.stale_after_s)
    # min/max the config leaves out come from the DBC (the summary says which)
    decoder = Decoder(db, config.signals, sampler.add, on_timeline_reset=sampler.shift,
                      names=(str(args.config), config.dbc_path.name))  # fmt: skip
    source = _open_source(args, config, decoder)
    timer = None
    if args.seconds is not None and isinstance(source, BusSource):
        timer = threading.Timer(args.seconds, source.close)
        timer.daemon = True
        timer.start()
    try:
        with source:
            samples = ingest(source, decoder, sampler)
    except KeyboardInterrupt:
        sampler.flush()
        samples = sampler.take()
    finally:
        if timer is not None:
            timer.cancel()
    table = samples_table(samples, sampler.inputs)
    if args.out:
        write_drive_log(args.out, table)
    report = counters(decoder, sampler, source, samples)
    if args.json:
        print(json.dumps(report, sort_keys=True))
    else:
        print_report(report, args.out)
    return 0 if decoder.frames_used else 1


def _open_source(args: argparse.Namespace, config: CanConfig, decoder: Decoder) -> CanSource:
    if args.log:
        return LogSource(args.log, warn_unreadable=False)  # the summary says it
    interface = args.interface or config.interface
    channel = args.channel or config.channel
    options = config.bus_options if interface == config.interface else {}
    filters = None if args.no_filter else decoder.can_filters()
    source = BusSource(
        interface, channel, can_filters=filters, idle_stop_s=args.idle_exit, **options
    )
    state = "listening on" if source.connected else "waiting for"
    what = "all IDs" if filters is None else f"{len(filters)} mapped IDs"
    print(f"packtherm decode: {state} {interface} {channel} ({what})", file=sys.stderr, flush=True)
    return source


def samples_table(samples: list[Sample], inputs: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Drive-log columns from the samples: time from the first sample, NaN where not valid."""
    n = len(samples)
    table = {c: np.full(n, np.nan) for c in DRIVE_COLUMNS}
    if not n:
        return table
    table["time_s"] = np.array([float(s.elapsed_s) for s in samples])
    values = np.array([s.value for s in samples])
    for i, name in enumerate(inputs):
        if name in table or np.isfinite(values[:, i]).any():  # cooling_w: only if sent
            table[name] = values[:, i]
    # as the drive log defines it: the backward difference, 0 at the first row
    v, t = table["speed_kmh"], table["time_s"]
    table["accel_mps2"][0] = 0.0 if np.isfinite(v[0]) else np.nan
    table["accel_mps2"][1:] = accel_from_speed_mps2(v[1:], v[:-1], np.diff(t))
    return table


def counters(
    decoder: Decoder, sampler: Sampler, source: CanSource, samples: list[Sample]
) -> dict[str, Any]:
    report = decoder.counters()
    report["mapped_inputs"] = [n for n in sampler.inputs if n in decoder.mapped_inputs]
    report["ranges_from_dbc"] = {
        name: [spec.min, spec.max] for name, spec in decoder.signals.items() if spec.range_from_dbc
    }
    report["samples"] = len(samples)
    report["start_unix_s"] = samples[0].time_s if samples else None
    report["stale_periods"] = sampler.counters()
    report["valid_samples"] = {
        name: int(sum(bool(s.valid[i]) for s in samples)) for i, name in enumerate(sampler.inputs)
    }
    report.update(source.counters())
    return report


def print_report(report: dict[str, Any], out: str | None) -> None:
    w = sys.stdout.write
    ranges = report.get("ranges_from_dbc") or {}
    if ranges:
        w(
            "valid range from the DBC (no min/max in the config): "
            + ", ".join(
                f"{k} {significant(lo)} to {significant(hi)}" for k, (lo, hi) in ranges.items()
            )
            + "\n"
        )
    seen, used = report["frames_seen"], report["frames_used"]
    w(f"frames seen {seen}, used {used}, rejected {seen - used}\n")
    for reason, n in report["rejected"].items():
        if n:
            w(f"  rejected {reason:<20} {n}\n")
    bad = {k: v for k, v in report["values_out_of_range"].items() if v}
    if bad:
        w("values out of range: " + ", ".join(f"{k} {v}" for k, v in bad.items()) + "\n")
    for key in ("timeline_resets", "unreadable_log_entries", "bus_episodes", "bus_reconnects"):
        if report.get(key):
            first = report.get("first_unreadable_log_entry") if key.startswith("unread") else None
            w(
                f"{key.replace('_', ' ')}: {report[key]}"
                + (f" (first {first})" if first else "")
                + "\n"
            )
    n = report["samples"]
    w(f"1 Hz samples: {n}" + (f" -> {Path(out)}" if out else "") + "\n")
    if n:
        w(f"  {'input':<16}{'valid':>8}{'stale periods':>15}\n")
        for name, valid in report["valid_samples"].items():
            if name in report["mapped_inputs"]:
                w(f"  {name:<16}{valid:>8}{report['stale_periods'][name]:>15}\n")
            else:
                w(f"  {name:<16}{'(not mapped)':>23}\n")
