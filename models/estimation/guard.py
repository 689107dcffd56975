"""Divergence test: normalised innovation squared (NIS) against its chi-square band.

Each tick adds the NIS of the measurements it used (nu^2 / S each, one degree of freedom
each). Over a window of the last W ticks the sum of a consistent filter's NIS is
chi-square with the summed degrees of freedom; a window above the 1 - p quantile is
"outside". `divergence_ticks` windows outside in a row mean the filter has lost the
measurements (a wrong start it is too sure of, a sensor swapped, a model far off), and
the estimator re-initialises from them. The quantiles are computed once for every
possible number of degrees of freedom, so a tick costs a few additions.
"""

from __future__ import annotations

from collections import deque

from scipy.stats import chi2

MAX_DOF_PER_TICK = 3  # voltage, temperature, BMS SOC


class DivergenceGuard:
    def __init__(self, window_ticks: int, p: float, divergence_ticks: int):
        self.window_ticks = window_ticks
        self.divergence_ticks = divergence_ticks
        dofs = range(window_ticks * MAX_DOF_PER_TICK + 1)
        self._limit = [float(chi2.isf(p, d)) if d else float("inf") for d in dofs]
        self._nis: deque[float] = deque(maxlen=window_ticks)
        self._dof: deque[int] = deque(maxlen=window_ticks)
        self.nis_sum = 0.0
        self.dof_sum = 0
        self.outside_run = 0

    def add(self, nis: float, dof: int) -> bool:
        """Record one tick; True when the filter has diverged (the caller resets)."""
        if len(self._nis) == self.window_ticks:
            self.nis_sum -= self._nis[0]
            self.dof_sum -= self._dof[0]
        self._nis.append(nis)
        self._dof.append(dof)
        self.nis_sum += nis
        self.dof_sum += dof
        full = len(self._nis) == self.window_ticks
        if full and self.nis_sum > self._limit[self.dof_sum]:
            self.outside_run += 1
        else:
            self.outside_run = 0
        return self.outside_run >= self.divergence_ticks

    def limit(self) -> float:
        """The current window's threshold (infinite while it holds no measurement)."""
        return self._limit[self.dof_sum]

    def clear(self) -> None:
        self._nis.clear()
        self._dof.clear()
        self.nis_sum = 0.0
        self.dof_sum = 0
        self.outside_run = 0

    def to_dict(self) -> dict:
        return {"nis": list(self._nis), "dof": list(self._dof), "outside_run": self.outside_run}

    def load(self, d: dict) -> None:
        self.clear()
        for nis, dof in zip(d.get("nis", []), d.get("dof", []), strict=True):
            self.add(float(nis), int(dof))
        self.outside_run = int(d.get("outside_run", 0))
