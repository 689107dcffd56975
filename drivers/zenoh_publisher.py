"""Publish the service's payloads over Zenoh: one AdvancedPublisher per kind, and liveliness.

Keys: `vehicle/{vehicle_id}/bms/thermal/{estimate|forecast|precool|health}`, JSON payloads
with `encoding=application/json`. Each publisher keeps a small cache of its last samples
and announces itself (publisher detection), so a late `AdvancedSubscriber` with history
gets the latest state at once; heartbeats let subscribers detect missed samples. A
liveliness token `vehicle/{vehicle_id}/bms/thermal/alive` exists while the service runs.

A put that fails is counted and the service goes on: a subscriber or a router that went
away must not stop the vehicle's loop. A peer that restarts reconnects by itself (zenoh).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterable
from typing import Any

import orjson

from .zenoh_session import ZenohSettings, open_session

log = logging.getLogger("packtherm.zenoh")

KINDS = ("estimate", "forecast", "precool", "health")
ROOT = "vehicle/{vehicle_id}/bms/thermal"
# the last minute of each kind at 1 Hz (a forecast is ~3 kB): what a subscriber that joins
# late, or started before the service, gets at once, and what miss recovery can resend
CACHE_SAMPLES = 60
HEARTBEAT_S = 1.0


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

    def __init__(self, settings: ZenohSettings, vehicle_id: str, kinds: Iterable[str] = KINDS):
        self.settings = settings
        self.vehicle_id = vehicle_id
        self.kinds = tuple(kinds)
        self.sent = dict.fromkeys(self.kinds, 0)
        self.failed = dict.fromkeys(self.kinds, 0)
        self._session: Any = None
        self._publishers: dict[str, Any] = {}
        self._token: Any = None

    def open(self) -> ZenohPublisher:
        import zenoh
        from zenoh.ext import CacheConfig, MissDetectionConfig, declare_advanced_publisher

        self._session = open_session(self.settings)
        for kind in self.kinds:
            self._publishers[kind] = declare_advanced_publisher(
                self._session,
                key_of(self.vehicle_id, kind),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                cache=CacheConfig(max_samples=CACHE_SAMPLES),
                sample_miss_detection=MissDetectionConfig(
                    heartbeat=HEARTBEAT_S, sporadic_heartbeat=None
                ),
                publisher_detection=True,
            )
        self._token = self._session.liveliness().declare_token(alive_key(self.vehicle_id))
        return self

    @property
    def session(self) -> Any:
        """The open zenoh session (None before `open`), for other publishers to share."""
        return self._session

    def put(self, kind: str, payload: dict[str, Any]) -> bool:
        """Publish one payload (JSON); False (and counted) if zenoh refused it."""
        try:
            self._publishers[kind].put(_encode(payload))
        except Exception as exc:  # zenoh raises ZError; a closed session raises others
            self.failed[kind] += 1
            if self.failed[kind] == 1:
                log.warning("zenoh put on %s failed (%s); counting and going on", kind, exc)
            return False
        self.sent[kind] += 1
        return True

    def close(self) -> None:
        for obj in (self._token, *self._publishers.values()):
            if obj is not None:
                with contextlib.suppress(Exception):  # already gone with a closed session
                    obj.undeclare()
        self._publishers.clear()
        self._token = None
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> ZenohPublisher:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
