"""`packtherm router [--listen ENDPOINT ...] [--connect ENDPOINT ...] [--zenoh-config FILE]`:
a depot Zenoh router that the fleet's vehicles connect to as clients or peers.

It is zenoh itself (eclipse-zenoh opened in router mode), not a relay of packtherm's: a
subscriber at the depot on `vehicle/*/bms/thermal/forecast` gets every vehicle that is
connected. The fleet grows past one router with zenoh's own router-to-router routing:
start each depot's router with `--connect` to the others (or give them a shared
configuration file with `connect/endpoints`), and vehicles connect to their nearest one.
Access control and TLS are set in the zenoh JSON5 file (`--zenoh-config`). Runs until
SIGTERM or Ctrl-C (or `--seconds`).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from packtherm.drivers.zenoh_session import (
    ZenohConfigError,
    ZenohSettings,
    ZenohUnavailableError,
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)
from packtherm.service.errors import UnavailableError, UserError

DEPOT_ENDPOINT = "tcp/0.0.0.0:7447"


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument("--seconds", type=float, help="stop after this long (default: until SIGTERM)")
    add_zenoh_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    if args.mode not in (None, "router"):
        raise UserError(f"--mode: a router runs in router mode, got {args.mode!r}")
    if args.seconds is not None and not args.seconds > 0:
        raise UserError(f"--seconds must be > 0, got {args.seconds!r}")
    defaults = ZenohSettings(mode="router", default_listen=(DEPOT_ENDPOINT,))
    try:
        settings = settings_from_args(args, defaults)
        session = open_session(settings)
    except ZenohUnavailableError as exc:
        raise UnavailableError(f"cannot start the router: {exc}") from None
    except ZenohConfigError as exc:
        raise UserError(f"cannot start the router: {exc}") from None
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        listen = ", ".join(settings.listen or defaults.default_listen)
        print(f"packtherm router: zid {session.info.zid()}, listening on {listen}", file=sys.stderr,
              flush=True)  # fmt: skip
        stop.wait(args.seconds)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        session.close()
    return 0
