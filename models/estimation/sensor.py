"""The temperature sensor as the filter sees it: first-order lag, offset, noise, quantisation.

reading = Q(T_s + offset + n), Q rounding to the step q, n ~ N(0, sigma_n^2), and T_s the
sensor's own temperature following the cell's with time constant tau (T_s = T without
lag). A quantised reading is not a noisy measurement of T_s of variance q^2/12: it says
the value lies in the band [r - q/2, r + q/2], and when it has just changed from the
neighbouring step it says the value has just crossed the edge between them. So:

- `band_site`: a reading -> the gradient and curvature of its log-likelihood at the
  estimate (the noise-softened band), a Newton step the estimator applies like a Kalman
  update. Deep inside the band nothing happens, outside it pulls to the edge, near an edge
  it weighs how likely the reading was: for a noisy sensor whose readings flicker.
- a reading that changed by one step, from a sensor with little noise -> a Gaussian
  measurement at the edge (the estimator does that update with `edge_sigma_k`); then an
  estimate outside the band is pulled to the edge it crossed and nothing happens inside.
- `lag_step`: the exact first-order lag over a tick for a cell temperature linear in time.
- `FlickerWatch`: tells the two kinds of sensor apart from their readings. A slowly
  varying temperature read without noise crosses an edge once; a noisy reading near an
  edge toggles between the two steps, which the edge update would take for crossings.

The same `lag_step`, `quantise` are what `signals.simulate_temp_sensor` uses to make a
sensor from truth, so the filter and the bench describe one sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

_SQRT2 = math.sqrt(2.0)


def quantise(x, step: float):
    """Round to the nearest multiple of `step` (halves up); `step` 0 leaves x as it is."""
    if step <= 0.0:
        return x
    return np.floor(np.asarray(x, dtype=float) / step + 0.5) * step


def lag_step(ts0, t0, t1, dt: float, tau: float):
    """Sensor temperature after dt for dT_s/dt = (T - T_s)/tau, T linear from t0 to t1.

    T_s(dt) = T1 + (T_s0 - T0) e - (T1 - T0) tau/dt (1 - e), e = exp(-dt/tau); tau 0 gives
    T_s = T1. Works on floats and arrays alike.
    """
    if tau <= 0.0:
        return t1
    a = dt / tau
    e = math.exp(-a)
    return t1 + (ts0 - t0) * e - (t1 - t0) * (-math.expm1(-a)) / a


def _truncated_exponential(rate: float, width: float) -> tuple[float, float]:
    """Mean and variance of a density ~ exp(-rate u) on [0, width] (rate >= 0)."""
    x = rate * width
    if x < 1e-6:  # flat: uniform on the band
        return 0.5 * width, width * width / 12.0
    if x > 50.0:  # the far edge does not matter
        return 1.0 / rate, 1.0 / (rate * rate)
    ex = math.expm1(x)
    return 1.0 / rate - width / ex, 1.0 / (rate * rate) - width * width * (ex + 1.0) / (ex * ex)


def _std_band_moments(alpha: float, beta: float) -> tuple[float, float, float]:
    """Mean, variance and log-probability of a standard normal restricted to [alpha, beta].

    Evaluated on the side where the restriction is in a tail (mirrored so the band's
    centre is at or above the mean), so that far outside the prior (alpha of 30 or 300)
    it returns the near edge, not NaN: there the density across the band is an
    exponential of rate alpha.
    """
    if alpha + beta < 0.0:
        m, v, lp = _std_band_moments(-beta, -alpha)
        return -m, v, lp
    qa = 0.5 * math.erfc(alpha / _SQRT2)  # upper tails: accurate where they are small
    qb = 0.5 * math.erfc(beta / _SQRT2)
    z = qa - qb
    if qa < 1e-290 or z < 1e-9 * qa or beta - alpha < 1e-3:  # far out (or denormal), thin band
        width = beta - alpha
        m, v = _truncated_exponential(max(alpha, 0.0), width)
        # mass: phi(alpha) times the band's width, or the tail's phi(alpha) / alpha
        reach = min(width, 1.0 / alpha) if alpha > 1.0 else width
        logp = -0.5 * alpha * alpha + math.log(reach / math.sqrt(2.0 * math.pi))
        return alpha + m, v, logp
    pa = math.exp(-0.5 * alpha * alpha)
    pb = math.exp(-0.5 * beta * beta)
    c = 1.0 / (math.sqrt(2.0 * math.pi) * z)
    mean = (pa - pb) * c
    var = 1.0 + (alpha * pa - beta * pb) * c - mean * mean
    return mean, max(var, 1e-12), math.log(z)


def band_site(mean: float, low: float, high: float, noise_sd: float) -> tuple[float, float]:
    """What one reading says about h, as a Gaussian site at the estimate: (g, H), the gradient
    and curvature of log L at h = `mean`, L(h) = P(h + n in [low, high]), n ~ N(0, noise_sd^2).

    With u = (x - h)/noise_sd restricted to the band's [alpha, beta], g = E[u] / sd and
    H = (1 - Var[u]) / sd^2 (`_std_band_moments`, stable in the tails). L is log-concave,
    so H >= 0. Deep inside a wide band g = H = 0: a reading that agrees with the estimate
    says nothing new, however often it is repeated (a Gaussian truncated again and again
    would grow ever surer). Outside it tends to a measurement at the edge of variance
    sd^2; near an edge it weighs how likely the reading was.
    """
    sd = noise_sd
    m, v, _ = _std_band_moments((low - mean) / sd, (high - mean) / sd)
    return m / sd, max(1.0 - v, 0.0) / (sd * sd)


def band_distance(value: float, low: float, high: float) -> float:
    """How far `value` lies outside [low, high] (0 inside): the band's innovation."""
    if value < low:
        return value - low
    if value > high:
        return value - high
    return 0.0


def band_of(reading: float, step: float) -> tuple[float, float]:
    """The band a quantised reading stands for."""
    return reading - 0.5 * step, reading + 0.5 * step


def first_order_lag(time_s: NDArray[np.float64], temp: NDArray[np.float64], tau: float):
    """A whole truth series through the lag, starting settled (T_s = T at the first sample)."""
    out = np.empty(len(temp))
    out[0] = temp[0]
    t = np.asarray(time_s, dtype=float)
    for k in range(1, len(temp)):
        out[k] = lag_step(out[k - 1], temp[k - 1], temp[k], t[k] - t[k - 1], tau)
    return out


@dataclass
class FlickerWatch:
    """Spots a quantised sensor's flickers: a one-step change undone within `window_s`.

    `observe` is called every tick with that tick's reading (NaN when there is none) and
    returns True when the reading undid the last change, back to the step before it, within
    the window. A change by more than one step (a jump, or a dropout's end) starts afresh.
    """

    step_k: float
    window_s: float
    last_k: float = math.nan  # the last valid reading
    direction: int = 0  # of the last one-step change: +1 up, -1 down, 0 none yet
    since_change_s: float = math.inf

    def observe(self, reading_k: float, dt_s: float) -> bool:
        self.since_change_s += dt_s
        if reading_k != reading_k or self.step_k <= 0.0:
            return False
        last, self.last_k = self.last_k, reading_k
        if last != last or reading_k == last:
            return False
        change = reading_k - last
        if abs(abs(change) - self.step_k) > 1e-6 * self.step_k:
            self.direction, self.since_change_s = 0, math.inf
            return False
        direction = 1 if change > 0 else -1
        flicker = direction == -self.direction and self.since_change_s <= self.window_s
        self.direction, self.since_change_s = direction, 0.0
        return flicker

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (NaN and infinity as None)."""
        return {
            "last_k": None if self.last_k != self.last_k else self.last_k,
            "direction": self.direction,
            "since_change_s": None if math.isinf(self.since_change_s) else self.since_change_s,
        }

    def load(self, d: dict[str, Any]) -> None:
        self.last_k = math.nan if d["last_k"] is None else float(d["last_k"])
        self.direction = int(d["direction"])
        self.since_change_s = (
            math.inf if d["since_change_s"] is None else float(d["since_change_s"])
        )
