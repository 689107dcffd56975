"""`packtherm dashboard [--http HOST:PORT] [--public] [--stale-after S] [zenoh flags]`: the
depot's live web page of every vehicle on `vehicle/*/bms/thermal/**`.

A fleet table, most urgent first (the temperature now with its sigma, T+60 s and T+120 s,
the peak and when, the pre-cool advice, the health, when each was last heard; stale after
S seconds unheard or as soon as its liveliness token goes), and per vehicle a chart of the
last 30 minutes with the current forecast of each scenario. The page updates live (server-
sent events) and loads nothing from elsewhere. Read-only, on 127.0.0.1:8470 by default:
any other address needs --public (docs/dashboard.md says what that exposes). By default it
connects, as a peer, to the service's default endpoint on this machine; at a depot, give
-e with the router's endpoint.
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import signal
import socket
import sys

from packtherm.drivers.zenoh_session import ZenohConfigError, add_zenoh_arguments
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber
from packtherm.service.commands.listen import subscriber_settings
from packtherm.service.errors import UnavailableError, UserError

DEFAULT_HTTP = "127.0.0.1:8470"


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument("--http", default=DEFAULT_HTTP, metavar="HOST:PORT",
                   help=f"where to serve the page (default {DEFAULT_HTTP}; port 0: any free one)")  # fmt: skip
    p.add_argument("--public", action="store_true",
                   help="allow an --http address beyond loopback (see docs/dashboard.md)")  # fmt: skip
    p.add_argument("--stale-after", type=float, default=10.0, metavar="S",
                   help="a vehicle unheard this long is stale (default 10 s)")  # fmt: skip
    p.add_argument("--seconds", type=float, help="stop after this long (default: until SIGTERM)")
    add_zenoh_arguments(p)
    p.set_defaults(func=run, needs=("aiohttp",))


def parse_http(text: str) -> tuple[str, int]:
    """(host, port) of HOST:PORT or [IPv6]:PORT."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UserError(f"--http: expected HOST:PORT, e.g. {DEFAULT_HTTP}, got {text!r}")
    return host.removeprefix("[").removesuffix("]"), int(port)


def is_loopback(host: str) -> bool:
    """True if every address `host` names is a loopback one."""
    try:
        infos = socket.getaddrinfo(host, None)
    except OSError as exc:
        raise UserError(f"--http: cannot resolve {host!r} ({exc})") from None
    return all(ipaddress.ip_address(str(info[4][0]).split("%")[0]).is_loopback for info in infos)


def run(args: argparse.Namespace) -> int:
    for name in ("seconds", "stale_after"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise UserError(f"--{name.replace('_', '-')} must be > 0, got {value!r}")
    host, port = parse_http(args.http)
    if not args.public and not is_loopback(host):
        raise UserError(
            f"--http {args.http} is beyond loopback: add --public to serve the fleet's "
            "data to that network (read docs/dashboard.md first)"
        )
    settings = subscriber_settings(args)
    from packtherm.service.dashboard.fleet import Fleet
    from packtherm.service.dashboard.pump import Pump

    fleet = Fleet()
    try:
        with ZenohSubscriber(settings, "*", "**", follow_liveliness=True) as sub:
            pump = Pump(sub, fleet).start()
            try:
                asyncio.run(serve(fleet, host, port, args))
            finally:
                pump.stop()
    except ZenohConfigError as exc:
        raise UserError(str(exc)) from None
    rejected = sum(fleet.rejected.values())
    print(f"packtherm dashboard: {len(fleet.vehicles)} vehicles heard, {rejected} payloads "
          "rejected", file=sys.stderr)  # fmt: skip
    return 0


async def serve(fleet, host: str, port: int, args: argparse.Namespace) -> None:
    """Serve until SIGTERM, SIGINT or --seconds."""
    from aiohttp import web

    from packtherm.service.dashboard.server import DashboardApp

    runner = web.AppRunner(DashboardApp(fleet, args.stale_after).app(), shutdown_timeout=1.0,
                           access_log=None)  # fmt: skip
    await runner.setup()
    try:
        await web.TCPSite(runner, host, port).start()
    except OSError as exc:
        await runner.cleanup()
        raise UnavailableError(f"cannot serve on {args.http}: {exc.strerror}") from None
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for s in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(s, stop.set)
    for address in runner.addresses:
        shown = f"[{address[0]}]" if ":" in address[0] else address[0]
        print(f"packtherm dashboard: serving http://{shown}:{address[1]}/ (read-only)",
              file=sys.stderr, flush=True)  # fmt: skip
    try:
        await asyncio.wait_for(stop.wait(), args.seconds)
    except TimeoutError:
        pass
    finally:
        await runner.cleanup()
