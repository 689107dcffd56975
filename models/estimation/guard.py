"""Divergence test: normalised innovation squared (NIS) against its chi-square band.

Each tick adds the NIS of the measurements it used (nu^2 / S each, one degree of freedom
each). Over a window of the last W ticks the sum of a consistent filter's NIS is
chi-square with the summed degrees of freedom; a window above the 1 - p quantile is
"outside". `divergence_ticks` windows outside in a row mean the filter has lost the
measurements (a wrong start it is too sure of, a sensor swapped, a model far off), and
the estimator re-initialises from them. The quantiles are computed once for every
possible number of degrees of freedom, so a tick costs a few additions.

The voltage's own NIS is kept beside the sum: `voltage_explains` says whether the window
would be inside its band without it. Then only the voltage model is off (a polarisation
the two RC branches do not have, building up over a long high-current charge) while the
temperature and SOC still agree with their readings, and a restart would throw away a
state that is right (the estimator widens its voltage bias instead).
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
        self._voltage_nis: deque[float] = deque(maxlen=window_ticks)  # NaN: no voltage update
        self.nis_sum = 0.0
        self.dof_sum = 0
        self.voltage_nis_sum = 0.0
        self.voltage_dof_sum = 0
        self.outside_run = 0

    def add(self, nis: float, dof: int, voltage_nis: float | None = None) -> bool:
        """Record one tick (`voltage_nis`: the voltage's share of `nis`, None if the tick
        had no voltage update); True when the filter has diverged (the caller acts)."""
        if len(self._nis) == self.window_ticks:
            self.nis_sum -= self._nis[0]
            self.dof_sum -= self._dof[0]
            old_v = self._voltage_nis[0]
            if old_v == old_v:
                self.voltage_nis_sum -= old_v
                self.voltage_dof_sum -= 1
        self._nis.append(nis)
        self._dof.append(dof)
        self.nis_sum += nis
        self.dof_sum += dof
        if voltage_nis is None:
            self._voltage_nis.append(float("nan"))
        else:
            self._voltage_nis.append(voltage_nis)
            self.voltage_nis_sum += voltage_nis
            self.voltage_dof_sum += 1
        full = len(self._nis) == self.window_ticks
        if full and self.nis_sum > self._limit[self.dof_sum]:
            self.outside_run += 1
        else:
            self.outside_run = 0
        return self.outside_run >= self.divergence_ticks

    def voltage_explains(self) -> bool:
        """The window is outside its band, and would be inside without the voltage's NIS,
        which the other measurements' own updates in it say (none: nobody can say)."""
        rest_dof = self.dof_sum - self.voltage_dof_sum
        rest = self.nis_sum - self.voltage_nis_sum
        return self.voltage_dof_sum > 0 and rest_dof > 0 and rest <= self._limit[rest_dof]

    def voltage_nis_mean(self) -> float:
        """Mean NIS of the window's voltage updates (0 if it has none)."""
        return self.voltage_nis_sum / self.voltage_dof_sum if self.voltage_dof_sum else 0.0

    def limit(self) -> float:
        """The current window's threshold (infinite while it holds no measurement)."""
        return self._limit[self.dof_sum]

    def clear(self) -> None:
        self._nis.clear()
        self._dof.clear()
        self._voltage_nis.clear()
        self.nis_sum = 0.0
        self.dof_sum = 0
        self.voltage_nis_sum = 0.0
        self.voltage_dof_sum = 0
        self.outside_run = 0

    def to_dict(self) -> dict:
        voltage = [None if v != v else v for v in self._voltage_nis]
        return {"nis": list(self._nis), "dof": list(self._dof), "voltage_nis": voltage,
                "outside_run": self.outside_run}  # fmt: skip

    def load(self, d: dict) -> None:
        """Resume from `to_dict` (a state saved before the voltage's share was kept: none)."""
        self.clear()
        nis, dof = d.get("nis", []), d.get("dof", [])
        voltage = d.get("voltage_nis") or [None] * len(nis)
        for n, k, v in zip(nis, dof, voltage, strict=True):
            self.add(float(n), int(k), None if v is None else float(v))
        self.outside_run = int(d.get("outside_run", 0))
