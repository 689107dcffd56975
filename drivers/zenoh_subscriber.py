"""Subscribe to the service's payloads over Zenoh (what `packtherm listen` shows).

An `AdvancedSubscriber` with history: on joining, and whenever a publisher appears later,
it asks the publishers' caches for what they hold (so a late subscriber sees the current
forecast at once, and one that started before the service gets its first ticks), and it
recovers from the cache or counts (`missed`) samples it missed (heartbeats and sequence
numbers). Payloads arrive as decoded JSON on a queue; one that is not JSON is counted,
not raised.
"""

from __future__ import annotations

import contextlib
import json
import queue
from dataclasses import dataclass
from typing import Any

from .zenoh_publisher import CACHE_SAMPLES, ROOT
from .zenoh_session import ZenohSettings, open_session


@dataclass(frozen=True)
class Received:
    key: str
    payload: dict[str, Any]


class ZenohSubscriber:
    """Payloads of `vehicle/{vehicle}/bms/thermal/{kind}` on `self.queue` (context manager)."""

    def __init__(self, settings: ZenohSettings, vehicle: str = "*", kinds: str = "*") -> None:
        self.settings = settings
        self.key = f"{ROOT.format(vehicle_id=vehicle)}/{kinds}"
        self.queue: queue.Queue[Received] = queue.Queue()
        self.undecodable = 0
        self.missed = 0
        self._session: Any = None
        self._sub: Any = None

    def open(self) -> ZenohSubscriber:
        from zenoh.ext import HistoryConfig, RecoveryConfig, declare_advanced_subscriber

        self._session = open_session(self.settings)
        self._sub = declare_advanced_subscriber(
            self._session,
            self.key,
            self._on_sample,
            history=HistoryConfig(detect_late_publishers=True, max_samples=CACHE_SAMPLES),
            recovery=RecoveryConfig(periodic_queries=None, heartbeat=True),
            subscriber_detection=True,
        )
        self._sub.sample_miss_listener(self._on_miss)
        return self

    def _on_sample(self, sample: Any) -> None:
        try:
            payload = json.loads(sample.payload.to_bytes())
        except (ValueError, UnicodeDecodeError, RecursionError):
            self.undecodable += 1
            return
        if isinstance(payload, dict):
            self.queue.put(Received(str(sample.key_expr), payload))
        else:
            self.undecodable += 1

    def _on_miss(self, miss: Any) -> None:
        self.missed += int(miss.nb)

    def alive(self, vehicle: str = "*") -> list[str]:
        """Keys of the services whose liveliness token is up."""
        replies = self._session.liveliness().get(f"{ROOT.format(vehicle_id=vehicle)}/alive")
        return [str(r.ok.key_expr) for r in replies if r.ok is not None]

    def close(self) -> None:
        if self._sub is not None:
            with contextlib.suppress(Exception):  # already gone with a closed session
                self._sub.undeclare()
            self._sub = None
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> ZenohSubscriber:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
