"""Zenoh session settings from the zenoh examples' flags, with safe defaults for a vehicle.

Flags: `--mode peer|client|router`, `--connect/-e ENDPOINT` (repeatable), `--listen/-l
ENDPOINT` (repeatable), `--zenoh-config FILE` (a zenoh JSON5 file: where TLS and access
control are set; flags override it). Without a file the service is a peer listening on
127.0.0.1:7447 only (zenoh's port), with multicast scouting off, so nothing on the
vehicle's networks sees it until it is told where to connect; `packtherm listen` connects
to that endpoint by default.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

MODES = ("peer", "client", "router")
SERVICE_ENDPOINT = "tcp/127.0.0.1:7447"  # where the service listens by default
ANY_LOOPBACK_PORT = "tcp/127.0.0.1:0"
# a subscriber tries its endpoint again every 0.1-0.5 s (zenoh's default backs off to 4 s),
# so one started before the service connects within half a second of it
QUICK_RECONNECT = {
    "connect/retry": '{"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}'
}


class ZenohConfigError(ValueError):
    """The Zenoh settings are unusable; the message names the flag or file."""


class ZenohUnavailableError(RuntimeError):
    """The settings are fine but the network is not, now: a port in use, no router to
    connect to. A supervisor should retry (the message names the endpoint)."""


_RUST_SOURCE = re.compile(r"\s*\bat \S+\.rs:\d+\.?")
_IN_USE = re.compile(r"bound to (\S+?):? \[.*?(Address already in use|address in use)", re.I | re.S)
_NO_ROUTER = re.compile(r"Unable to connect to any of \[?([^\]]*)\]?", re.I)


def open_session(settings: ZenohSettings):
    """`zenoh.open` on these settings; `ZenohUnavailableError` for a runtime condition (a port
    in use, no router), `ZenohConfigError` otherwise, each one line without zenoh's
    Rust source locations."""
    import zenoh

    conf = settings.zenoh_config()
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise classify_open_error(str(exc)) from None


def classify_open_error(text: str) -> ZenohConfigError | ZenohUnavailableError:
    """The exception a failed `zenoh.open` means (see `open_session`)."""
    if match := _IN_USE.search(text):
        return ZenohUnavailableError(
            f"cannot listen on {match.group(1)}: the address is in use (another zenoh "
            "process on this port?)"
        )
    if match := _NO_ROUTER.search(text):
        return ZenohUnavailableError(f"cannot connect to {match.group(1).strip() or 'a router'}")
    return ZenohConfigError(f"cannot open the zenoh session: {_RUST_SOURCE.sub('', text)}")


@dataclass(frozen=True)
class ZenohSettings:
    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] | None = None  # None: default_listen unless the file sets it
    default_listen: tuple[str, ...] = (SERVICE_ENDPOINT,)
    config_file: Path | None = None
    multicast_scouting: bool = False
    extra: dict[str, str] = field(default_factory=dict)  # config path -> JSON5 value

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ZenohConfigError(f"--mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        for flag, endpoints in (("--connect", self.connect), ("--listen", self.listen or ())):
            for e in endpoints:
                if "/" not in e:
                    raise ZenohConfigError(
                        f"{flag}: an endpoint looks like tcp/HOST:PORT, got {e!r}"
                    )

    def zenoh_config(self):
        """The `zenoh.Config` for `zenoh.open`."""
        import zenoh

        if self.config_file is not None:
            try:
                conf = zenoh.Config.from_file(str(self.config_file))
            except Exception as exc:  # zenoh raises ZError for unreadable or invalid JSON5
                raise ZenohConfigError(f"--zenoh-config {self.config_file}: {exc}") from None
        else:
            conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        listen = (
            self.listen
            if self.listen is not None
            else (None if self.config_file is not None else self.default_listen)
        )
        if listen is not None:
            conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if self.config_file is None or not self.multicast_scouting:
            conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        for key, value in self.extra.items():
            conf.insert_json5(key, value)
        return conf


def add_zenoh_arguments(p: argparse.ArgumentParser) -> None:
    """The zenoh examples' session flags."""
    g = p.add_argument_group("zenoh session (default: peer on 127.0.0.1, no multicast scouting)")
    g.add_argument("--mode", "-m", choices=MODES, help="zenoh session mode (default peer)")
    g.add_argument("--connect", "-e", action="append", metavar="ENDPOINT",
                   help="endpoint to connect to, e.g. tcp/10.0.0.1:7447 (repeatable)")  # fmt: skip
    g.add_argument("--listen", "-l", action="append", metavar="ENDPOINT",
                   help="endpoint to listen on (repeatable)")  # fmt: skip
    g.add_argument("--zenoh-config", metavar="FILE",
                   help="zenoh JSON5 configuration (TLS, access control); flags override it")  # fmt: skip


def settings_from_args(
    args: argparse.Namespace,
    defaults: ZenohSettings,
) -> ZenohSettings:
    """Flags over `defaults` (e.g. the service config's, or a command's own)."""
    file = args.zenoh_config or defaults.config_file
    return ZenohSettings(
        mode=args.mode or defaults.mode,
        connect=tuple(args.connect) if args.connect else defaults.connect,
        listen=tuple(args.listen) if args.listen else defaults.listen,
        config_file=Path(file) if file else None,
        multicast_scouting=defaults.multicast_scouting,
        default_listen=defaults.default_listen,
        extra=dict(defaults.extra),
    )
