"""Where a run left the cell's parameter grid: how often, and how far beyond each edge.

The TECM clamps its parameter lookups at the grid's edges, which is right for the hot path
(a step never fails, an estimator sees a continuous model), but a run that leaves the grid
(e.g. an ambient of -10 degC for a cell identified at 15-45 degC) then runs on the edge's
parameters. `GridExcursions` is fed each step's state, or a whole `TecmArrays` profile, and
records per axis and side the number of samples beyond the edge and the furthest
excursion, so a command can say so once per run (`summary`) and a report or the service's
health can carry the counts (`to_dict`, `from_dict`).

Axes and edges: SOC (fraction) and temperature (degC) on the tighter of the resistance
grid and the OCV table (a lookup in either is clamped); |current| (cell, A) above the
largest tested current in table mode (Butler-Volmer extrapolates in current by its own
law, and below the smallest tested current a table holds its low-current node, which is
where a cell at rest is, so neither is counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..numbers import significant
from ..units import KELVIN
from .params import CellParameters

# axis -> (what a person calls it, unit of a distance beyond the edge, unit of the edge)
AXES = {
    "soc": ("SOC", "", ""),
    "temp_c": ("temperature", " K", " °C"),
    "current_a": ("|current|", " A", " A"),
}


@dataclass
class Side:
    """Samples beyond one edge of one axis, and the furthest distance beyond it."""

    samples: int = 0
    max: float = 0.0

    def add(self, n: int, furthest: float) -> None:
        self.samples += n
        if furthest > self.max:
            self.max = furthest


class GridExcursions:
    """Accumulates grid excursions of one run (or a service's lifetime) for one cell."""

    def __init__(self, cell: CellParameters) -> None:
        self.edges: dict[str, tuple[float, float]] = {
            "soc": (
                max(float(cell.soc_axis[0]), float(cell.ocv_soc_axis[0])),
                min(float(cell.soc_axis[-1]), float(cell.ocv_soc_axis[-1])),
            ),
            "temp_c": (
                max(float(cell.temp_axis_c[0]), float(cell.ocv_temp_axis_c[0])),
                min(float(cell.temp_axis_c[-1]), float(cell.ocv_temp_axis_c[-1])),
            ),
        }
        if cell.current_dependence == "table":
            self.edges["current_a"] = (-math.inf, float(cell.current_axis_a[-1]))
        self.samples = 0
        self.samples_outside = 0  # beyond any edge
        self.below = {axis: Side() for axis in self.edges}
        self.above = {axis: Side() for axis in self.edges}

    # ------------------------------------------------------------------ feeding

    def add(self, soc: float, temp_c: float, current_abs_a: float = 0.0) -> bool:
        """One sample (a 1 Hz tick: a few comparisons); True if it was outside the grid."""
        self.samples += 1
        outside = False
        for axis, x in (("soc", soc), ("temp_c", temp_c), ("current_a", current_abs_a)):
            edges = self.edges.get(axis)
            if edges is None:
                continue
            lo, hi = edges
            if x < lo:  # False for NaN (no measurement: no excursion)
                self.below[axis].add(1, lo - x)
                outside = True
            elif x > hi:
                self.above[axis].add(1, x - hi)
                outside = True
        self.samples_outside += outside
        return outside

    def add_many(
        self, soc: ArrayLike, temp_c: ArrayLike, current_abs_a: ArrayLike | None = None
    ) -> int:
        """Many samples (arrays of one length; NaN is no excursion); returns how many were outside."""
        values = {"soc": np.asarray(soc, dtype=float), "temp_c": np.asarray(temp_c, dtype=float)}
        n = len(values["soc"])
        if current_abs_a is not None:
            values["current_a"] = np.abs(np.asarray(current_abs_a, dtype=float))
        outside = np.zeros(n, dtype=bool)
        for axis, x in values.items():
            edges = self.edges.get(axis)
            if edges is None:
                continue
            lo, hi = edges
            low, high = x < lo, x > hi  # False for NaN
            if low.any():
                self.below[axis].add(int(low.sum()), float(np.max(lo - x[low])))
            if high.any():
                self.above[axis].add(int(high.sum()), float(np.max(x[high] - hi)))
            outside |= low | high
        self.samples += n
        k = int(outside.sum())
        self.samples_outside += k
        return k

    def add_trajectory(self, traj: Any) -> int:
        """A `Tecm.simulate` trajectory (cell SOC, temperature in K, cell current)."""
        return self.add_many(traj.soc, np.asarray(traj.temp_k) - KELVIN, traj.current_a)

    def merge(self, other: GridExcursions) -> None:
        """Add another accumulator's counts (e.g. one drive's into a run's)."""
        self.samples += other.samples
        self.samples_outside += other.samples_outside
        for axis in self.edges:
            if axis in other.edges:
                self.below[axis].add(other.below[axis].samples, other.below[axis].max)
                self.above[axis].add(other.above[axis].samples, other.above[axis].max)

    # ------------------------------------------------------------------ reading

    @property
    def outside(self) -> bool:
        return self.samples_outside > 0

    def summary(self) -> str | None:
        """One line for people, e.g. "temperature up to 25 K below the grid's 15 °C (1181 of
        1181 samples)"; None when the run stayed on the grid."""
        if not self.outside:
            return None
        parts = []
        for axis, (name, unit, edge_unit) in AXES.items():
            if axis not in self.edges:
                continue
            for side, where, edge in (
                (self.below[axis], "below", self.edges[axis][0]),
                (self.above[axis], "above", self.edges[axis][1]),
            ):
                if side.samples:
                    parts.append(
                        f"{name} up to {significant(side.max, 2)}{unit} {where} the grid's "
                        f"{significant(edge)}{edge_unit} ({side.samples} of {self.samples} samples)"
                    )
        return "outside the cell's parameter grid, run on its edge values: " + "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: samples, samples_outside, and per axis its grid edges and, per side,
        the samples beyond the edge and the furthest distance (SOC fraction, K, A)."""
        d: dict[str, Any] = {"samples": self.samples, "samples_outside": self.samples_outside}
        for axis, (lo, hi) in self.edges.items():
            d[axis] = {
                "grid": [None if math.isinf(lo) else lo, hi],
                "below": {"samples": self.below[axis].samples, "max": self.below[axis].max},
                "above": {"samples": self.above[axis].samples, "max": self.above[axis].max},
            }
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], cell: CellParameters) -> GridExcursions:
        """Resume counts saved by `to_dict` (e.g. the service's state across a restart)."""
        g = cls(cell)
        g.samples = int(d.get("samples", 0))
        g.samples_outside = int(d.get("samples_outside", 0))
        for axis in g.edges:
            a = d.get(axis) or {}
            for side, into in (("below", g.below), ("above", g.above)):
                s = a.get(side) or {}
                into[axis] = Side(int(s.get("samples", 0)), float(s.get("max", 0.0)))
        return g
