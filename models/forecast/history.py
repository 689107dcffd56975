"""The input history the 1 Hz loop pushes every tick: a preallocated ring buffer.

Each tick holds the raw channels (`channels.CHANNELS`: pack current, pack voltage, speed,
acceleration, SOC, pedal, ambient) and the temperature estimate of that tick (`temp_c`).
`push` writes one row into the preallocated array, with no allocation beyond Python's
floats.

Stale or missing values (NaN or infinity, e.g. a CAN signal older than the sampler's
limit) are *held*: the channel's last valid value is written and the tick's bit for that
channel is set in `stale` (bit j = column j of `COLUMNS`). Holding keeps the forecast
running through a dropped frame (a hold of a few seconds changes a two-minute forecast
little, while a gap would stop it); the bits let a caller see how much of a window was
held. A channel with no valid value yet stays NaN; `window(..., fill=...)` fills such
leading gaps with the first valid value after them or, if there is none, the given
default.

`to_dict`/`from_dict` give a JSON-safe copy (NaN as null) so the service can persist the
history and resume after a restart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .channels import CHANNELS

COLUMNS = (*CHANNELS, "temp_c")
I_TEMP = len(CHANNELS)
SCHEMA = "packtherm.forecast-history/1"


class InputHistory:
    """The last `capacity` ticks of `COLUMNS`, oldest first on read."""

    def __init__(self, capacity: int = 900) -> None:
        if capacity < 2:
            raise ValueError(f"history capacity must be >= 2 ticks, got {capacity}")
        self.capacity = int(capacity)
        self._data = np.full((self.capacity, len(COLUMNS)), np.nan)
        self._stale = np.zeros(self.capacity, dtype=np.uint16)
        self._last = [math.nan] * len(COLUMNS)
        self._count = 0

    def __len__(self) -> int:
        return min(self._count, self.capacity)

    @property
    def ticks(self) -> int:
        """Ticks pushed since the history began (including those that fell out)."""
        return self._count

    def push(
        self,
        current_a: float,
        voltage_v: float,
        speed_kmh: float,
        accel_mps2: float,
        soc: float,
        pedal_pct: float,
        ambient_c: float,
        temp_c: float,
    ) -> None:
        """Append one tick (pack current A, pack voltage V, km/h, m/s2, SOC 0-1, %, degC,
        the tick's temperature estimate degC); non-finite values are held (module doc)."""
        slot = self._count % self.capacity
        row = self._data[slot]
        last = self._last
        stale = 0
        values = (current_a, voltage_v, speed_kmh, accel_mps2, soc, pedal_pct, ambient_c, temp_c)
        for j, v in enumerate(values):
            v = float(v)
            if math.isfinite(v):
                last[j] = v
            else:
                v = last[j]
                stale |= 1 << j
            row[j] = v
        self._stale[slot] = stale
        self._count += 1

    def _order(self, n: int) -> NDArray[np.intp]:
        n = min(n, len(self))
        end = self._count % self.capacity
        return (np.arange(end - n, end)) % self.capacity

    def _rows(self, n: int) -> NDArray[np.float64]:
        """A copy of the last min(n, len) rows, oldest first: slices, not `_order`'s fancy
        index (the forecasts read two windows a tick)."""
        n = min(n, len(self))
        end = self._count % self.capacity
        if n <= end:
            return self._data[end - n : end].copy()
        return np.concatenate((self._data[end - n :], self._data[:end]))

    def window(self, n: int, fill: Mapping[str, float] | None = None) -> NDArray[np.float64]:
        """The last min(n, len) ticks, (m, len(COLUMNS)), oldest first (a copy).

        With `fill` (column -> default), NaN left by a channel that had no valid value yet
        is replaced by that channel's first valid value later in the window, or the default.
        """
        block = self._rows(n)
        if fill is not None and np.isnan(block).any():
            _fill_leading(block, fill)
        return block

    def stale_window(self, n: int) -> NDArray[np.uint16]:
        """Stale bits of the last min(n, len) ticks, oldest first."""
        return self._stale[self._order(n)]

    def latest(self) -> NDArray[np.float64]:
        """The last tick (a copy); NaN everywhere before the first push."""
        if not self._count:
            return np.full(len(COLUMNS), np.nan)
        return self._data[(self._count - 1) % self.capacity].copy()

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe state: rows oldest first, NaN as None."""
        order = self._order(self.capacity)
        return {
            "schema": SCHEMA,
            "capacity": self.capacity,
            "ticks": self._count,
            "columns": list(COLUMNS),
            "rows": [[_json(v) for v in row] for row in self._data[order].tolist()],
            "stale": self._stale[order].tolist(),
            "last_valid": [_json(v) for v in self._last],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> InputHistory:
        """Inverse of `to_dict`; a malformed mapping raises ValueError naming the field."""
        if d.get("schema") != SCHEMA:
            raise ValueError(f"history schema must be '{SCHEMA}', got {d.get('schema')!r}")
        if list(d.get("columns", [])) != list(COLUMNS):
            raise ValueError(f"history columns must be {list(COLUMNS)}")
        try:
            h = cls(int(d["capacity"]))
            ticks = int(d["ticks"])
            rows = np.array([[_unjson(v) for v in r] for r in d["rows"]], dtype=float)
            stale = np.asarray(d["stale"], dtype=np.uint16)
            last = [_unjson(v) for v in d["last_valid"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"history: malformed field ({exc})") from None
        n = min(ticks, h.capacity)
        if ticks < 0 or rows.shape != (n, len(COLUMNS)) or stale.shape != (n,):
            raise ValueError(f"history: {ticks} ticks need {n} rows of {len(COLUMNS)} values")
        if len(last) != len(COLUMNS):
            raise ValueError("history: last_valid needs one value per column")
        h._count = ticks
        h._data[h._order(n)] = rows
        h._stale[h._order(n)] = stale
        h._last = last
        return h


def _fill_leading(block: NDArray[np.float64], fill: Mapping[str, float]) -> None:
    for j, name in enumerate(COLUMNS):
        col = block[:, j]
        bad = np.isnan(col)
        if not bad.any():
            continue
        good = np.flatnonzero(~bad)
        col[bad] = col[good[0]] if good.size else float(fill.get(name, 0.0))


def _json(v: float) -> float | None:
    return None if math.isnan(v) else v


def _unjson(v: Any) -> float:
    return math.nan if v is None else float(v)
