"""Does the model still explain the temperature readings? The filter's consistency figure
and what it does when the answer is no.

Every informative temperature update (a band edge crossed, an estimate outside its band, a
noisy sensor's band site) has a normalised innovation nu^2 / S, chi-square with one degree
of freedom for a filter whose P is honest: mean 1, beyond 3 sigma (9) on 0.27 % of updates.
One far beyond it says the temperature is further from the prediction than P allows: the
cell file's model is worse than the filter believed. Then the filter widens the measured
temperature's variance (the cell's and a lagged sensor's together: the model put them both
there) by exactly what makes the innovation a `trust_gate_sigma` one, before the update.
The update then moves the temperature to the reading instead of pouring the surprise into
whatever factor P happened to correlate with it: with a 3 mK sigma and a 0.1 K error at an
edge, a 1 degC sensor's update had set the cooling factor from 1.0 to 4.3 and held the
estimate 0.8 K off (docs/estimator.md).

The consistency figure is the mean NIS of the last `trust_window` informative updates
(about 1 when the model is as good as the filter thinks); the model counts as distrusted
for `distrust_hold_s` after a widening, and `summary()` says when and by how much.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import EstimatorConfig
from .layout import StatePositions


class ModelTrust:
    """Rolling NIS of the temperature updates; widens P on a gate violation (docstring)."""

    def __init__(self, config: EstimatorConfig, at: StatePositions, counters: dict[str, int]):
        self.config, self.counters = config, counters
        self._gate = config.trust_gate_sigma**2
        self._common = [i for i in (at.temp_k, at.sensor_temp_k) if i is not None]
        self._nis: deque[float] = deque(maxlen=config.trust_window)
        self.since_widened_s = math.inf
        self.last_widening: dict[str, float] = {}

    def tick(self, dt_s: float) -> None:
        self.since_widened_s += dt_s

    def gate(self, p: NDArray[np.float64], pxz: NDArray[np.float64], s: float, nu: float) -> float:
        """Record an informative update's NIS; widen P (and P_xz) in place if it is beyond
        the gate. Returns the innovation's variance after it."""
        nis = nu * nu / s
        self._nis.append(float(nis))
        if not nis > self._gate:
            return s
        add = nu * nu / self._gate - s
        for i in self._common:
            for j in self._common:
                p[i, j] += add
            pxz[i] += add
        self.counters["model_widenings"] += 1
        self.since_widened_s = 0.0
        self.last_widening = {"innovation_k": float(nu), "sigma_before_k": math.sqrt(s),
                              "variance_added_k2": float(add)}  # fmt: skip
        return s + add

    @property
    def nis_mean(self) -> float:
        """The consistency figure: mean NIS of the recent informative updates (NaN: none)."""
        return float(sum(self._nis)) / len(self._nis) if self._nis else math.nan

    @property
    def distrusted(self) -> bool:
        return self.since_widened_s <= self.config.distrust_hold_s

    def summary(self) -> dict[str, Any]:
        """For a health report: the figure, the flag, and what was done last."""
        last = None
        if self.last_widening:
            action = (
                "widened the temperature variance so that the innovation was "
                f"{self.config.trust_gate_sigma:g} sigma"
            )
            last = {**self.last_widening, "ago_s": self.since_widened_s, "action": action}
        return {
            "temp_nis_mean": self.nis_mean,
            "temp_updates_in_window": len(self._nis),
            "model_distrusted": self.distrusted,
            "widenings": self.counters["model_widenings"],
            "last_widening": last,
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "nis": list(self._nis),
            "since_widened_s": None if math.isinf(self.since_widened_s) else self.since_widened_s,
            "last_widening": dict(self.last_widening),
        }

    def load(self, d: dict[str, Any]) -> None:
        self._nis.clear()
        self._nis.extend(float(v) for v in d.get("nis", []))
        since = d.get("since_widened_s")
        self.since_widened_s = math.inf if since is None else float(since)
        self.last_widening = {k: float(v) for k, v in d.get("last_widening", {}).items()}
