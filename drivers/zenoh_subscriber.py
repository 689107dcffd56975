"""Subscribe to the service's payloads over Zenoh (what `packtherm listen` shows).

An `AdvancedSubscriber` with history: on joining, and whenever a publisher appears later,
it asks the publishers' caches for what they hold (so a late subscriber sees the current
forecast at once, and one that started before the service gets its first ticks), and it
recovers from the cache or counts (`missed`) samples it missed (heartbeats and sequence
numbers). Payloads arrive as decoded JSON on a queue; one that is not JSON is counted,
not raised.

With `follow_liveliness` (the dashboard), liveliness is followed by a liveliness subscriber
with history (the tokens already up are
reported on joining, then each one that appears or goes), not by polling: a poll whose
reply is late under load would report a running service as gone.
"""

from __future__ import annotations

import contextlib
import json
import queue
import threading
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

    def __init__(
        self,
        settings: ZenohSettings,
        vehicle: str = "*",
        kinds: str = "*",
        follow_liveliness: bool = False,
    ) -> None:
        self.settings = settings
        self.follow_liveliness = follow_liveliness
        self.key = f"{ROOT.format(vehicle_id=vehicle)}/{kinds}"
        self.alive_key = f"{ROOT.format(vehicle_id=vehicle)}/alive"
        self.queue: queue.Queue[Received] = queue.Queue()
        self.undecodable = 0
        self.missed = 0
        self._session: Any = None
        self._sub: Any = None
        self._alive_sub: Any = None
        self._tokens: dict[str, bool] = {}  # liveliness key -> up (False: it went)
        self._tokens_lock = threading.Lock()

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
        if self.follow_liveliness:
            self._alive_sub = self._session.liveliness().declare_subscriber(
                self.alive_key, self._on_token, history=True
            )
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

    def _on_token(self, sample: Any) -> None:
        from zenoh import SampleKind

        with self._tokens_lock:
            self._tokens[str(sample.key_expr)] = sample.kind == SampleKind.PUT

    def liveliness(self) -> dict[str, bool]:
        """Liveliness keys seen since joining (`follow_liveliness`): True while the token is
        up, False once it went (a service never seen is absent: unknown, not gone)."""
        with self._tokens_lock:
            return dict(self._tokens)

    def close(self) -> None:
        for sub in (self._sub, self._alive_sub):
            if sub is not None:
                with contextlib.suppress(Exception):  # already gone with a closed session
                    sub.undeclare()
        self._sub = self._alive_sub = None
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> ZenohSubscriber:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
