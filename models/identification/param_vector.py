"""Named parameters of a bounded least-squares problem, in the order the solver sees them.

A fit adds its parameters by name with a start value and bounds, holds some at a given
value, drops those a problem variant does not have, and reads the solver's vector back by
name. Holding keeps a parameter in the vector between bounds `HOLD_WIDTH` apart (relative),
so a held and a free parameter give problems of the same shape and the solver's scaling
treats them alike.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

HOLD_WIDTH = 1e-9  # a held parameter's upper bound is value * (1 + HOLD_WIDTH)
START_MARGIN = 1e-9  # start values are kept this fraction of the bound span inside


class ParameterVector:
    """Ordered names with start values and bounds."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self._start: list[float] = []
        self._lo: list[float] = []
        self._hi: list[float] = []

    def add(self, name: str, start: float, lo: float, hi: float) -> None:
        """Append a free parameter."""
        if name in self.names:
            raise ValueError(f"parameter {name!r} added twice")
        self.names.append(name)
        self._start.append(float(start))
        self._lo.append(float(lo))
        self._hi.append(float(hi))

    def add_held(self, name: str, value: float) -> None:
        """Append a parameter held at `value`."""
        self.add(name, value, value, value * (1.0 + HOLD_WIDTH))

    def hold(self, name: str, value: float) -> None:
        """Hold an added parameter at `value`."""
        k = self.index(name)
        self._start[k], self._lo[k], self._hi[k] = value, value, value * (1.0 + HOLD_WIDTH)

    def start_at(self, name: str, value: float) -> None:
        """Change an added parameter's start value."""
        self._start[self.index(name)] = float(value)

    def remove(self, name: str) -> None:
        k = self.index(name)
        for seq in (self.names, self._start, self._lo, self._hi):
            del seq[k]

    def index(self, name: str) -> int:
        return self.names.index(name)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(lower, upper) bound arrays in vector order."""
        return np.array(self._lo), np.array(self._hi)

    def start(self) -> NDArray[np.float64]:
        """Start vector, kept strictly inside the bounds."""
        lo, hi = self.bounds()
        margin = START_MARGIN * (hi - lo)
        return np.clip(np.array(self._start), lo + margin, hi - margin)

    def unpack(self, x: NDArray[np.float64], defaults: Mapping[str, float]) -> dict[str, float]:
        """{name: value} of the first len(names) entries of x, on top of `defaults` (the
        values of parameters a problem variant left out)."""
        values = dict(defaults)
        values.update(zip(self.names, x, strict=False))
        return values
