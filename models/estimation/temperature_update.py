"""The temperature sensor's Kalman update: what a quantised reading says, tick by tick.

A reading that changed by one step places the value at the band edge between the two
steps (the `edge` update); one that did not confines it to the band: nothing happens
inside (a reading that agrees with the estimate says nothing new, however often it
repeats), and an estimate outside it is put back on the edge it crossed without P
shrinking (`_project`). A noisy sensor whose readings flicker at an edge is read by its
noise-softened band instead (`soft`, `sensor.band_site`);
`auto` starts with the edge update and turns soft when the readings flicker
(`sensor.FlickerWatch`). The measured quantity is the sensor's own temperature (lagged, if
the layout holds one) plus its learned offset.

A crossing happened somewhere within the tick: at its end the value lies past the edge by
up to what the temperature moved in the tick, so the edge measurement sits half of that
past the edge with that spread's variance (a twelfth of its square) besides the noise and
`edge_sigma_k`. Every informative update first goes through `trust.ModelTrust`'s gate.

"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import EstimatorConfig
from .layout import StatePositions
from .sensor import FlickerWatch, band_distance, band_of, band_site
from .trust import ModelTrust
from .unscented import scalar_update

NAN = math.nan


class TemperatureUpdate:
    """The sensor's update and what it remembers between ticks (its last reading, the
    band mode, the flicker watch)."""

    def __init__(
        self,
        config: EstimatorConfig,
        at: StatePositions,
        counters: dict[str, int],
        trust: ModelTrust,
    ):
        self.config, self.at, self.counters, self.trust = config, at, counters, trust
        self.band_mode = config.band_mode
        self.flicker = FlickerWatch(config.sensor_step_k, config.flicker_window_s)
        self.previous_reading_k = NAN  # last tick's reading, NaN if it had none
        n = 1 + max(i for i in (getattr(at, f) for f in at.__slots__) if i is not None)
        frozen = np.zeros(n, dtype=bool)
        for i in (at.ln_heat_scale, at.ln_cooling_scale):
            if i is not None:
                frozen[i] = True
        self._soft_frozen = frozen if frozen.any() else None

    def watch_flicker(self, reading_k: float, dt: float) -> None:
        """Count the sensor's flickers; `flicker_count` of them turn auto's edge update soft:
        it assumes a reading changes only when the value crosses an edge, and a sensor whose
        readings flicker has noise it was not told of (weigh its bands instead)."""
        if not self.flicker.observe(reading_k, dt):
            return
        self.counters["flickers"] += 1
        cfg = self.config
        if (
            cfg.band_update == "auto"
            and self.band_mode == "edge"
            and self.counters["flickers"] >= cfg.flicker_count
        ):
            self.band_mode = "soft"
            self.counters["band_turned_soft"] += 1

    def measured(self, x: NDArray[np.float64], p: NDArray[np.float64]):
        """(P_xz, predicted reading before quantisation, its variance) of the sensor."""
        i, j = self.at.sensed_temp_k, self.at.sensor_offset_k
        pxz = p[:, i].copy()
        m = x[i]
        if j is not None:
            pxz += p[:, j]
            m += x[j]
        return pxz, float(m), float(pxz[i] + (pxz[j] if j is not None else 0.0))

    def update(
        self, x: NDArray[np.float64], p: NDArray[np.float64], reading: float, moved_k: float = 0.0
    ) -> tuple[float, float]:
        """Apply one reading (kelvin, known offset off) in place: (innovation, NIS).
        `moved_k`: how far the measured temperature moved in the tick's prediction."""
        cfg = self.config
        pxz, m, s2 = self.measured(x, p)
        noise2 = cfg.sensor_noise_k**2
        q = cfg.sensor_step_k
        if q <= 0.0:
            return self._apply(x, p, pxz, s2 + max(noise2, 1e-8), reading - m)
        prev = self.previous_reading_k
        edge_mode = self.band_mode == "edge"
        if edge_mode and prev == prev and abs(abs(reading - prev) - q) < 1e-6 * q:
            self.counters["edge_updates"] += 1
            spread = abs(moved_k)
            past = 0.5 * spread if reading > prev else -0.5 * spread
            s = s2 + noise2 + cfg.edge_sigma_k**2 + spread * spread / 12.0
            return self._apply(x, p, pxz, s, 0.5 * (reading + prev) + past - m)
        low, high = band_of(reading, q)
        d = band_distance(m, low, high)
        if edge_mode:
            if d != 0.0:  # the estimate has left the band: put it back on the edge it crossed
                self.counters["band_updates"] += 1
                return self._project(x, p, pxz, s2, noise2, d)
            return 0.0, 0.0
        g, h = band_site(m, low, high, max(math.sqrt(noise2), 1e-3 * q))
        if h * s2 < 1e-9:  # a reading that agrees with the estimate: nothing new
            return 0.0, 0.0
        self.counters["band_updates"] += 1
        r = 1.0 / h  # the site as a pseudo-measurement z = m + g/H of variance 1/H
        return self._apply(x, p, pxz, s2 + r, g * r, self._soft_frozen)

    def _project(self, x, p, pxz, s2: float, noise2: float, d: float) -> tuple[float, float]:
        """An estimate `d` outside the band of an unchanged reading: the mean moves so the
        measured temperature sits on the edge (and the states correlated with it by their
        share), P is left as it is. The reading says the value has not crossed; it does not
        say where below the edge it is, and pulled there tick after tick as a measurement,
        P shrank to millikelvin while the value stayed 0.1 K below the edge (tune drive
        s53, case c). Returns (innovation, NIS), after the trust gate."""
        s = s2 + noise2
        nis = d * d / s
        s2 = self.trust.gate(p, pxz, s, -d) - noise2
        if s2 > 0.0:
            x -= pxz * (d / s2)
        return -d, nis

    def _apply(self, x, p, pxz, s: float, nu: float, frozen=None) -> tuple[float, float]:
        """The trust gate, then the scalar update: (innovation, NIS before any widening)."""
        nis = nu * nu / s
        s = self.trust.gate(p, pxz, s, nu)
        scalar_update(x, p, pxz, s, nu, frozen)
        return nu, nis

    def to_dict(self) -> dict[str, Any]:
        prev = self.previous_reading_k
        return {
            "previous_reading_k": None if prev != prev else prev,
            "band_update": self.band_mode,
            "flicker": self.flicker.to_dict(),
        }

    def load(self, d: dict[str, Any]) -> None:
        """Resume `to_dict` output (a state saved before the flicker watch starts it afresh)."""
        prev = d["previous_reading_k"]
        self.previous_reading_k = NAN if prev is None else float(prev)
        if "flicker" in d:
            if d["band_update"] not in ("edge", "soft"):
                raise ValueError(f"estimator state: band_update {d['band_update']!r}")
            self.band_mode = d["band_update"]
            self.flicker.load(d["flicker"])
