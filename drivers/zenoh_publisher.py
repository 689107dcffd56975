"""Publish the service's payloads over Zenoh: one AdvancedPublisher per kind, and liveliness.

Keys: `vehicle/{vehicle_id}/bms/thermal/{estimate|forecast|precool|health}`, JSON payloads
with `encoding=application/json`. Each publisher keeps a small cache of its last samples
and announces itself (publisher detection), so a late `AdvancedSubscriber` with history
gets the latest state at once; heartbeats let subscribers detect missed samples. A
liveliness token `vehicle/{vehicle_id}/bms/thermal/alive` exists while the service runs.

The first put waits (at most `MATCH_WAIT_S`, once, in `open`) until a subscriber somewhere
matches one of the keys. A restarted service whose subscribers reconnect a moment later
would otherwise publish its first samples into its cache only, and an AdvancedSubscriber
that then gets a newer sample live before its history reply drops the older ones without
counting them missed (zenoh 1.10's AdvancedSubscriber delivers the first live sample of a
new publisher at once). Matched first, they all go live, in order.

A put that fails is counted and the service goes on: a subscriber or a router that went
away must not stop the vehicle's loop. A peer that restarts reconnects by itself (zenoh).
A session that cannot be opened yet (its port in use, no router for a client) can be
opened in the background (`open_in_background`): until it is, puts are counted as
`unpublished` and return False, and the caller's loop goes on.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import orjson

from .zenoh_session import ZenohSettings, ZenohUnavailableError, open_session

log = logging.getLogger("packtherm.zenoh")

KINDS = ("estimate", "forecast", "precool", "health")
ROOT = "vehicle/{vehicle_id}/bms/thermal"
# the last minute of each kind at 1 Hz (a forecast is ~3 kB): what a subscriber that joins
# late, or started before the service, gets at once, and what miss recovery can resend
CACHE_SAMPLES = 60
HEARTBEAT_S = 1.0
MATCH_WAIT_S = 2.0  # at open: how long to wait for a subscriber before the first put
MATCH_POLL_S = 0.02


def _encode(payload: dict[str, Any]) -> bytes:
    """Compact JSON, ten times faster than json.dumps (orjson; numpy arrays and scalars
    natively): the same values, small numbers written 6e-6 where Python writes 6e-06. The
    payload builders write an unknown number as None; a NaN that slipped through becomes
    null, never invalid JSON."""
    return orjson.dumps(payload, option=orjson.OPT_SERIALIZE_NUMPY)


def key_of(vehicle_id: str, kind: str) -> str:
    return f"{ROOT.format(vehicle_id=vehicle_id)}/{kind}"


def alive_key(vehicle_id: str) -> str:
    return f"{ROOT.format(vehicle_id=vehicle_id)}/alive"


class ZenohPublisher:
    """A session with one AdvancedPublisher per payload kind (context manager)."""

    def __init__(
        self,
        settings: ZenohSettings,
        vehicle_id: str,
        kinds: Iterable[str] = KINDS,
        match_wait_s: float = MATCH_WAIT_S,
    ):
        self.settings = settings
        self.match_wait_s = match_wait_s
        self.matched_at_open: bool | None = None  # a subscriber matched before the first put
        self.vehicle_id = vehicle_id
        self.kinds = tuple(kinds)
        self.sent = dict.fromkeys(self.kinds, 0)
        self.failed = dict.fromkeys(self.kinds, 0)
        self.unpublished = dict.fromkeys(self.kinds, 0)  # put before the session was open
        self.open_failures = 0  # background attempts that found the network not there
        self._session: Any = None
        self._publishers: dict[str, Any] = {}
        self._token: Any = None
        self._closing = threading.Event()
        self._opener: threading.Thread | None = None

    def open(self) -> ZenohPublisher:
        import zenoh
        from zenoh.ext import CacheConfig, MissDetectionConfig, declare_advanced_publisher

        session = open_session(self.settings)
        publishers = {}
        for kind in self.kinds:
            publishers[kind] = declare_advanced_publisher(
                session,
                key_of(self.vehicle_id, kind),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                cache=CacheConfig(max_samples=CACHE_SAMPLES),
                sample_miss_detection=MissDetectionConfig(
                    heartbeat=HEARTBEAT_S, sporadic_heartbeat=None
                ),
                publisher_detection=True,
            )
        self._token = session.liveliness().declare_token(alive_key(self.vehicle_id))
        self.matched_at_open = self._wait_for_a_subscriber(session)
        self._session = session
        self._publishers = publishers  # last: a put from another thread sees all or none
        return self

    def _wait_for_a_subscriber(self, session: Any) -> bool:
        """Whether a subscriber matched one of the keys within `match_wait_s` (plain probe
        publishers: an AdvancedPublisher does not expose its matching status)."""
        probes = [session.declare_publisher(key_of(self.vehicle_id, k)) for k in self.kinds]
        try:
            deadline = time.monotonic() + self.match_wait_s
            while not any(p.matching_status.matching for p in probes):
                if time.monotonic() >= deadline or self._closing.is_set():
                    log.debug("zenoh: no subscriber after %.1f s; publishing", self.match_wait_s)
                    return False
                time.sleep(MATCH_POLL_S)
            return True
        finally:
            for p in probes:
                with contextlib.suppress(Exception):
                    p.undeclare()

    def open_in_background(
        self, delays: Iterable[float], on_open: Callable[[ZenohPublisher], None] | None = None
    ) -> None:
        """Try `open` again after each delay, in a thread, until it works (then `on_open`)
        or `close`; each attempt that finds the network not there is counted."""

        def attempts() -> None:
            for delay in delays:
                if self._closing.wait(delay):
                    return
                try:
                    self.open()
                except ZenohUnavailableError as exc:
                    self.open_failures += 1
                    log.debug("zenoh still unavailable: %s", exc)
                    continue
                except Exception as exc:  # a config error here was not one at the first try
                    log.error("zenoh: giving up opening the session: %s", exc)
                    return
                log.warning(
                    "zenoh: session open after %d more attempt(s); publishing",
                    self.open_failures + 1,
                )
                if on_open is not None:
                    on_open(self)
                return

        self._opener = threading.Thread(target=attempts, name="zenoh-open", daemon=True)
        self._opener.start()

    @property
    def connected(self) -> bool:
        """The session is open (it may still have no route to anyone)."""
        return bool(self._publishers)

    def counters(self) -> dict[str, Any]:
        """Health view: whether the session is open, and what was not published."""
        return {"session_open": self.connected, "open_failures": self.open_failures,
                "matched_at_open": self.matched_at_open,
                "unpublished": dict(self.unpublished), "put_failures": dict(self.failed)}  # fmt: skip

    @property
    def session(self) -> Any:
        """The open zenoh session (None before `open`), for other publishers to share."""
        return self._session

    def put(self, kind: str, payload: dict[str, Any]) -> bool:
        """Publish one payload (JSON); False (and counted) if zenoh refused it or the
        session is not open yet."""
        publisher = self._publishers.get(kind)
        if publisher is None:
            self.unpublished[kind] += 1
            return False
        try:
            publisher.put(_encode(payload))
        except Exception as exc:  # zenoh raises ZError; a closed session raises others
            self.failed[kind] += 1
            if self.failed[kind] == 1:
                log.warning("zenoh put on %s failed (%s); counting and going on", kind, exc)
            return False
        self.sent[kind] += 1
        return True

    def close(self) -> None:
        self._closing.set()
        if self._opener is not None:
            self._opener.join(timeout=10.0)
            self._opener = None
        for obj in (self._token, *self._publishers.values()):
            if obj is not None:
                with contextlib.suppress(Exception):  # already gone with a closed session
                    obj.undeclare()
        self._publishers = {}
        self._token = None
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> ZenohPublisher:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
