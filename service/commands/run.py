"""`packtherm run --config CONFIG [--log FILE [--speed X]] [--vehicle-id ID] [zenoh flags]`:
the onboard service.

Every second: the 1 Hz sample from the CAN bus, the Kalman-corrected TECM estimate, one
closed-loop forecast per configured scenario, the pre-cooling advice, all published over
Zenoh on `vehicle/{id}/bms/thermal/{estimate|forecast|precool|health}`. With `--log` it
replays a CAN log in log time instead of reading the bus (X times real time; 0 as fast as
possible) and stops at its end. Under systemd it sends READY=1 after the first tick and
WATCHDOG=1 every healthy tick. SIGTERM/SIGINT finish the tick, save the state and exit 0.
A configuration error is one line and exit status 78 (EX_CONFIG).

When the Zenoh session cannot be opened (its port in use, no router for a client), a live
service starts anyway: it estimates, saves its state and feeds the watchdog, counts what
it could not publish, and opens the session in the background as soon as it can (every
`LIVE_RETRY_S` at most). Exiting instead would lose the vehicle's data while systemd
restarted it, again and again. A replay has nothing to lose by waiting: its log is still
there, and the point of it is what it publishes; it tries `OPEN_RETRIES_S`, then exits 75
(EX_TEMPFAIL) so whoever started it retries later.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import time
from typing import Any

from packtherm.drivers.can_source import SourceError
from packtherm.drivers.log_source import LogSource
from packtherm.drivers.signal_map import SignalMapError
from packtherm.drivers.vss_zenoh import DEFAULT_PREFIX, VssZenohPublisher
from packtherm.drivers.zenoh_publisher import ZenohPublisher, key_of
from packtherm.drivers.zenoh_session import (
    ZenohConfigError,
    ZenohUnavailableError,
    add_zenoh_arguments,
    settings_from_args,
)
from packtherm.models.cell.params import CellParameterError
from packtherm.models.forecast import ModelFileError
from packtherm.service.errors import ServiceConfigError, UnavailableError, UserError
from packtherm.service.onboard.config import ConfigError, ServiceConfig, load_config
from packtherm.service.onboard.runner import Runner
from packtherm.service.onboard.vss_signals import SIGNALS
from packtherm.service.onboard.vss_sink import VssSink

log = logging.getLogger("packtherm.service")
OPEN_RETRIES_S = (1.0, 2.0)  # a replay's busy port or missing router: three tries in 3 s
LIVE_RETRY_S = 30.0  # a live service's background attempts back off to this


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.split("\n\n")[1]
    p.add_argument("--config", help="service config YAML (default: the bundled example)")
    p.add_argument("--log", metavar="FILE", help="replay this CAN log instead of reading the bus")
    p.add_argument("--speed", type=float, default=1.0,
                   help="with --log: times real time (default 1; 0 = as fast as possible)")  # fmt: skip
    p.add_argument("--vehicle-id", help="override the config's vehicle_id")
    p.add_argument("--state-dir", help="override the config's state directory")
    p.add_argument("--no-state", action="store_true", help="neither resume nor save the state")
    p.add_argument("--vss-prefix", default=DEFAULT_PREFIX, metavar="PREFIX",
                   help="zenoh prefix of the VSS signals (default vehicle/{vehicle_id}/vss; "
                   "'' for KUKSA's zenoh provider's own Vehicle/... keys; docs/vss.md)")  # fmt: skip
    p.add_argument("--kuksa", metavar="HOST:PORT",
                   help="also provide the VSS signals to this KUKSA databroker (needs the kuksa extra)")  # fmt: skip
    add_zenoh_arguments(p)
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> ServiceConfig:
    """The config with the command's flags over the environment over the file."""
    overrides: dict[str, Any] = {}
    if args.vehicle_id:
        overrides["vehicle_id"] = args.vehicle_id
    if getattr(args, "state_dir", None):
        overrides["state.dir"] = args.state_dir
    try:
        config = load_config(args.config, overrides=overrides)
        zenoh = settings_from_args(args, config.zenoh)
    except (ConfigError, ZenohConfigError, ValueError) as exc:
        raise ServiceConfigError(str(exc)) from None
    return _replace_zenoh(config, zenoh)


def _replace_zenoh(config: ServiceConfig, zenoh) -> ServiceConfig:
    from dataclasses import replace

    return replace(config, zenoh=zenoh)


def run(args: argparse.Namespace) -> int:
    if args.speed is None or not math.isfinite(args.speed) or args.speed < 0:
        raise UserError(f"--speed must be >= 0, got {args.speed!r}")
    if args.speed != 1.0 and not args.log:
        raise UserError("--speed goes with --log (a live bus runs in real time)")
    config = config_from_args(args)
    log_source = None
    if args.log:  # read up to its first frame now: a bad log is said before anything starts
        try:
            log_source = LogSource(args.log, speed=None if args.speed == 0 else args.speed)
        except SourceError as exc:
            raise UserError(str(exc)) from None
    vid = config.vehicle_id
    publisher = ZenohPublisher(config.zenoh, vid)
    sink = VssSink(publisher, [])
    try:
        runner = Runner(config, sink, frame_source=log_source, save_state=not args.no_state)
    except (CellParameterError, ModelFileError, SignalMapError, SourceError) as exc:
        raise ServiceConfigError(str(exc)) from None
    announce(config, runner, args)
    previous = {
        s: signal.signal(s, lambda *_: runner.stop()) for s in (signal.SIGTERM, signal.SIGINT)
    }
    try:
        sink.outputs += kuksa_outputs(args)
        if args.log:
            open_publisher(publisher)
            sink.outputs.append(vss_on_zenoh(args, vid, publisher))
        else:
            open_live(publisher, lambda p: sink.outputs.append(vss_on_zenoh(args, vid, p)))
        try:
            runner.run()
        except SourceError as exc:
            raise UserError(str(exc)) from None
    finally:
        publisher.close()
        for s, h in previous.items():
            signal.signal(s, h)
    st = runner.stats
    print(
        f"packtherm run: {st.ticks} ticks, {st.published.get('forecast', 0)} forecasts published, "
        f"{runner.pipeline.advisor.switches} pre-cool switches, {st.overruns} overruns; "
        f"state {'saved' if runner.state.saves else 'not saved'}",
        file=sys.stderr,
    )
    return 0


def vss_on_zenoh(args: argparse.Namespace, vehicle_id: str, publisher: ZenohPublisher):
    """The VSS signals on the publisher's (open) zenoh session."""
    return VssZenohPublisher(publisher.session, args.vss_prefix.format(vehicle_id=vehicle_id))


def kuksa_outputs(args: argparse.Namespace) -> list:
    """With --kuksa, the VSS signals to a KUKSA databroker (needs the kuksa extra)."""
    if not args.kuksa:
        return []
    from packtherm.drivers.kuksa_sink import KuksaPublisher
    from packtherm.service.extras import require

    require("kuksa-client")
    host, _, port = args.kuksa.rpartition(":")
    if not host or not port.isdigit():
        raise UserError(f"--kuksa: expected HOST:PORT, e.g. 127.0.0.1:55555, got {args.kuksa!r}")
    datatypes = {s.path: s.datatype for s in SIGNALS}
    return [KuksaPublisher(host, int(port), datatypes).open()]


def open_publisher(publisher: ZenohPublisher) -> None:
    """Open the Zenoh session, retrying a runtime condition (a port in use, no router) after
    each of `OPEN_RETRIES_S`; then `UnavailableError` (exit 75: systemd restarts it)."""
    for wait_s in (*OPEN_RETRIES_S, None):
        try:
            publisher.open()
            return
        except ZenohConfigError as exc:
            raise ServiceConfigError(str(exc)) from None
        except ZenohUnavailableError as exc:
            publisher.close()
            if wait_s is None:
                raise UnavailableError(f"zenoh: {exc}") from None
            log.warning("zenoh: %s; trying again in %g s", exc, wait_s)
            time.sleep(wait_s)


def open_live(publisher: ZenohPublisher, on_open) -> None:
    """Open the session now if the network is there; else say so and keep trying in the
    background while the service runs (module docstring). A config error still exits 78."""
    try:
        publisher.open()
    except ZenohConfigError as exc:
        raise ServiceConfigError(str(exc)) from None
    except ZenohUnavailableError as exc:  # nothing was opened: open() failed in zenoh.open
        log.warning(
            "zenoh: %s; estimating without publishing, trying again (up to every %g s)",
            exc,
            LIVE_RETRY_S,
        )
        publisher.open_in_background(_backoff(1.0, LIVE_RETRY_S), on_open)
        return
    on_open(publisher)


def _backoff(first_s: float, max_s: float):
    delay = first_s
    while True:
        yield delay
        delay = min(2 * delay, max_s)


def announce(config: ServiceConfig, runner: Runner, args: argparse.Namespace) -> None:
    """What the service starts with: where it publishes, what is missing, what was resumed."""
    say = lambda msg: print(f"packtherm run: {msg}", file=sys.stderr, flush=True)  # noqa: E731
    pace = "as fast as possible" if args.speed == 0 else f"at {args.speed:g}x real time"
    source = (
        f"log {args.log} {pace}" if args.log else f"{config.can.interface} {config.can.channel}"
    )
    say(f"vehicle {config.vehicle_id}, {config.pack} pack, hA {config.cooling_w_per_k:g} W/K per cell, "
        f"reading {source}")  # fmt: skip
    say(f"publishing on {key_of(config.vehicle_id, '{estimate,forecast,precool,health}')}")
    for name, what in config.missing_inputs().items():
        say(f"input {name} not on the bus: {what}")
    if args.no_state:
        say("state: not resumed, not saved (--no-state)")
    else:
        say(f"state {runner.state_path}: {runner.resume()}")
