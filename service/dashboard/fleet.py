"""What the dashboard heard of each vehicle: the latest vetted payload of each kind, 30
minutes of estimates and advice (in the vehicle's own clock), when it was last heard on
the dashboard's clock, and whether its liveliness token is up; plus what was rejected.

Thread-safe: zenoh's threads `ingest`, the web server reads `snapshot`/`since`.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from . import checks

HISTORY_S = 1800.0
MAX_POINTS = 4000  # per vehicle: 30 min at 1 Hz, and room for a burst of cached history
MAX_VEHICLES = 500  # beyond this a new vehicle id is rejected (memory stays bounded)


@dataclass
class Vehicle:
    vehicle_id: str
    heard_s: float = 0.0  # the dashboard's wall clock
    latest: dict[str, dict[str, Any]] = field(default_factory=dict)  # kind -> vetted fields
    # [seq, t, temp_c, sigma_k, sensor_c, tick] of each estimate; [seq, t, recommend] of advice
    points: deque[list[Any]] = field(default_factory=lambda: deque(maxlen=MAX_POINTS))
    advice: deque[list[Any]] = field(default_factory=lambda: deque(maxlen=MAX_POINTS))
    alive: bool | None = None  # its liveliness token up; None: no token seen yet
    seq: int = 0
    reset_t: float | None = None  # when the estimator last re-initialised (vehicle clock)

    def keep(self, kind: str, got: dict[str, Any]) -> None:
        before = self.latest.get(kind)
        if before is not None and got["t"] < before["t"]:
            if got["tick"] != 1:
                raise checks.RejectedError("older than the payload already kept")
            self.points.clear()  # the service restarted on an earlier clock (a replay)
            self.advice.clear()
        if kind == "estimate" and before is not None and got["resets"] > before["resets"]:
            self.reset_t = got["t"]
        self.latest[kind] = got
        self.seq += 1
        if kind == "estimate" and got["temp_c"] is not None:
            self.points.append(
                [self.seq, got["t"], got["temp_c"], got["sigma_k"], got["sensor_c"], got["tick"]]
            )
        elif kind == "precool":
            self.advice.append([self.seq, got["t"], got["recommend"]])
        self._trim(got["t"])

    def _trim(self, now_t: float) -> None:
        for series in (self.points, self.advice):
            while series and series[0][1] < now_t - HISTORY_S:
                series.popleft()


class Fleet:
    """Every vehicle heard, by id, and the count of rejected payloads by reason."""

    def __init__(self, clock: Callable[[], float] = time.time) -> None:
        self.clock = clock
        self.vehicles: dict[str, Vehicle] = {}
        self.rejected: Counter[str] = Counter()
        self._lock = threading.Lock()

    def ingest(self, key: str, payload: dict[str, Any]) -> bool:
        """Keep one payload received on `key`; False (and counted) if it was rejected."""
        try:
            vehicle_id, kind = checks.split_key(key)
            got = checks.VET[kind](payload, vehicle_id)
            with self._lock:
                v = self.vehicles.get(vehicle_id)
                if v is None:
                    if len(self.vehicles) >= MAX_VEHICLES:
                        raise checks.RejectedError("too many vehicles")
                    v = self.vehicles[vehicle_id] = Vehicle(vehicle_id)
                v.keep(kind, got)
                v.heard_s = self.clock()
        except checks.RejectedError as exc:
            with self._lock:
                self.rejected[str(exc)] += 1
            return False
        return True

    def reject(self, reason: str, n: int = 1) -> None:
        """Count payloads rejected before they reached `ingest` (e.g. not JSON)."""
        with self._lock:
            self.rejected[reason] += n

    def set_alive(self, alive: dict[str, bool]) -> None:
        """Vehicle id -> whether its liveliness token is up; a vehicle absent is unknown."""
        with self._lock:
            for vid, v in self.vehicles.items():
                v.alive = alive.get(vid)

    def read(self, fn: Callable[[dict[str, Vehicle], Counter[str]], Any]) -> Any:
        """fn(vehicles, rejected) under the lock: a consistent view for the web server."""
        with self._lock:
            return fn(self.vehicles, self.rejected)
