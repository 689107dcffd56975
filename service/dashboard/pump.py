"""Feed a `ZenohSubscriber`'s payloads into a `Fleet` (one thread), and every second the
liveliness tokens it has seen come and go (another), so a vehicle whose service stopped
turns stale at once rather than after the stale timeout.
"""

from __future__ import annotations

import contextlib
import queue
import re
import threading

from packtherm.drivers.zenoh_subscriber import ZenohSubscriber

from .fleet import Fleet

_ALIVE = re.compile(r"^vehicle/([^/]+)/bms/thermal/alive$")


def alive_by_id(tokens: dict[str, bool]) -> dict[str, bool]:
    """Vehicle id -> token up, from liveliness keys `vehicle/{id}/bms/thermal/alive`."""
    return {m.group(1): up for k, up in tokens.items() if (m := _ALIVE.match(k))}


class Pump:
    """Two daemon threads between a subscriber and a fleet (`start`, `stop`)."""

    def __init__(self, sub: ZenohSubscriber, fleet: Fleet, alive_every_s: float = 1.0) -> None:
        self.sub = sub
        self.fleet = fleet
        self.alive_every_s = alive_every_s
        self._stop = threading.Event()
        self._undecodable = 0
        self._threads = [
            threading.Thread(target=self._samples, name="dashboard-samples", daemon=True),
            threading.Thread(target=self._liveliness, name="dashboard-alive", daemon=True),
        ]

    def start(self) -> Pump:
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=5.0)

    def _samples(self) -> None:
        while not self._stop.is_set():
            try:
                got = self.sub.queue.get(timeout=0.2)
            except queue.Empty:
                continue
            finally:
                self._count_undecodable()
            self.fleet.ingest(got.key, got.payload)

    def _count_undecodable(self) -> None:
        now = self.sub.undecodable
        if now > self._undecodable:
            self.fleet.reject("not a JSON object", now - self._undecodable)
            self._undecodable = now

    def _liveliness(self) -> None:
        while not self._stop.wait(self.alive_every_s):
            with contextlib.suppress(Exception):  # a session closing under us
                self.fleet.set_alive(alive_by_id(self.sub.liveliness()))
