"""The HPPC log: the columns of the HPPC CSV as arrays, the one definition of that format.

Columns (cell level, discharge current positive, degC at the edges):
`time_s,current_a,voltage_v,temp_c,ambient_c,soc_pct`. The TECM synthesiser and the
physics reference write it, identification reads it, `drivers.csv_log` stores it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

HPPC_COLUMNS = ("time_s", "current_a", "voltage_v", "temp_c", "ambient_c", "soc_pct")


@dataclass(frozen=True)
class HppcLog:
    """One HPPC log; `name` (e.g. the file) is used in messages and reports."""

    name: str
    time_s: NDArray[np.float64]
    current_a: NDArray[np.float64]
    voltage_v: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    ambient_c: NDArray[np.float64]
    soc_pct: NDArray[np.float64]

    @classmethod
    def from_table(cls, name: str, table: Mapping[str, NDArray[np.float64]]) -> HppcLog:
        """From a table with (at least) the HPPC columns."""
        return cls(name, *(np.asarray(table[c], dtype=float) for c in HPPC_COLUMNS))

    def to_table(self) -> dict[str, NDArray[np.float64]]:
        """The HPPC columns as a table (what `drivers.csv_log.write_hppc_log` writes)."""
        return {c: getattr(self, c) for c in HPPC_COLUMNS}

    def first_non_finite(self) -> tuple[int, str] | None:
        """(data row, column) of the first NaN or infinite value (header = row 1), or None."""
        for col in HPPC_COLUMNS:
            bad = np.nonzero(~np.isfinite(getattr(self, col)))[0]
            if bad.size:
                return int(bad[0]) + 2, col
        return None
