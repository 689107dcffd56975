"""Pre-cooling advice from a temperature forecast: when the pack will pass its upper limit,
how much extra cooling would keep it below, and a recommendation that does not flap.

For a forecast T(t), t = 1..H s, and a limit T_lim (default 35 degC, the top of the
15-35 degC band the paper names as the optimum):

- peak: max T(t) and when;
- crossing: the first t with T(t) >= T_lim; the lead time is the time left until then;
- cooling power: the constant extra heat removal (pack, W) that keeps every forecast point
  at or below the ceiling, P = C_pack max_t (T(t) - T_ceil)+ / t, with C_pack the pack's
  lumped thermal mass (series x parallel x m c). Applied from now, an extra P lowers the
  temperature at t by P t / C_pack (lumped model; the feedback of the lower temperature
  on the pack's own cooling is left out, which errs towards more cooling). The ceiling is
  the limit, or the temperature now when the pack is already above it: then P stops the
  rise. Holding the limit itself would have to undo the excess within the first second
  (P = C_pack x excess / 1 s: 40 kW for 0.07 K on a 160S5P bus pack), which no chiller
  can and no controller should be told.
- the cooler's lag: a chiller's cooling reaches the cells through its coolant loop, a
  first-order lag of `cooler_tau_s`. Asked for P from now, with D0 reaching the cells now,
  it has taken out P t_e + D0 tau (1 - e^(-t/tau)) by t, t_e = t - tau (1 - e^(-t/tau)),
  so P = max_t (C_pack excess(t) - D0 tau (1 - e^(-t/tau)))+ / t_e: more than the
  lag-free figure for a crossing soon, less while the coolant is already cold. With
  `cooler_tau_s` 0 (the default) this is the formula above (and D0 plays no part).

The forecast starts from the estimate, whose temperature is uncertain by its sigma (the
estimator's calibrated one), and over a two-minute horizon a start error carries on almost
unchanged (the pack's thermal time constant is an hour). So the advice is made on the
forecast raised by `sigma_margin` x sigma: with the default 2, the pack is below what the
advice assumes with about 98 % confidence, where a forecast taken at its word would leave
it at 50 % on the limit. An estimator that distrusts its model has a wide sigma, and the
advice then starts earlier; one that knows the temperature to a few mK changes nothing.
The forecast's own error is not in that sigma (the NARX's is measured in docs/forecast.md).

The recommendation switches on when the forecast reaches the limit and off only once the
peak has fallen `hysteresis_k` below it, each state held at least `min_on_s` / `min_off_s`
(a 1 Hz forecast wobbling around the limit would otherwise toggle the chiller).

What is asked of the chiller: while the recommendation is on, `cooling_power_w` is the
required power, but never less than `min_power_w`, the least a chiller can usefully give
(its compressor's minimum stable output). A crossing that needs less is still a crossing,
so the recommendation switches on, and a recommendation held on by the hysteresis asks
for that minimum; "pre-cool at 0 kW" is never said. While it is off, `cooling_power_w` is
0. `required_power_w` is the exact figure either way.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


class PrecoolSettingsError(ValueError):
    """Invalid pre-cooling settings; the message names the field."""


@dataclass(frozen=True)
class PrecoolSettings:
    limit_c: float = 35.0
    hysteresis_k: float = 0.5
    min_on_s: float = 60.0
    min_off_s: float = 30.0
    min_power_w: float = 1000.0  # the least a recommendation asks for (module docstring)
    sigma_margin: float = 2.0  # advise on the forecast + this many of the estimate's sigma
    cooler_tau_s: float = 0.0  # the cooler's lag to the cells (module docstring); 0: none

    def __post_init__(self) -> None:
        if not (math.isfinite(self.limit_c) and -40.0 <= self.limit_c <= 100.0):
            raise PrecoolSettingsError(
                f"limit_c: must be within -40..100 degC, got {self.limit_c!r}"
            )
        names = ("hysteresis_k", "min_on_s", "min_off_s", "min_power_w", "sigma_margin")
        for name in (*names, "cooler_tau_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise PrecoolSettingsError(f"{name}: must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class Advice:
    """The advice of one tick (temperatures degC, times s from now, power W for the pack)."""

    recommend: bool
    changed: bool  # the recommendation switched this tick
    limit_c: float
    peak_c: float  # the forecast's own peak (without the margin)
    peak_in_s: int
    crossing_in_s: int | None  # first second the forecast + margin reaches the limit, or None
    cooling_power_w: float  # what is asked: 0 while off, at least min_power_w while on
    required_power_w: float  # extra pack cooling that holds the forecast at the ceiling
    reason: str
    margin_k: float = 0.0  # added to the forecast: sigma_margin x the estimate's sigma

    def to_dict(self) -> dict[str, Any]:
        return {
            "recommend": self.recommend,
            "changed": self.changed,
            "limit_c": self.limit_c,
            "peak_c": round(self.peak_c, 4),
            "peak_in_s": self.peak_in_s,
            "crossing_in_s": self.crossing_in_s,
            "lead_time_s": self.crossing_in_s,
            "cooling_power_w": round(self.cooling_power_w, 1),
            "required_power_w": round(self.required_power_w, 1),
            "reason": self.reason,
            "margin_k": round(self.margin_k, 4),
        }


def assess(
    temps_c: NDArray[np.float64],
    limit_c: float,
    pack_thermal_mass_j_per_k: float,
    start_c: float | None = None,
    cooler_tau_s: float = 0.0,
    cooling_now_w: float = 0.0,
) -> tuple[float, int, int | None, float]:
    """(peak, seconds to the peak, seconds to the first crossing or None, cooling power W)
    of a forecast `temps_c` (t = 1..H s) that starts at `start_c` now, for a cooler of lag
    `cooler_tau_s` delivering `cooling_now_w` now (module docstring)."""
    t = np.asarray(temps_c, dtype=float)
    k = int(t.argmax())  # ndarray methods: numpy's functions wrap these same calls
    above = (t >= limit_c).nonzero()[0]
    crossing = int(above[0]) + 1 if above.size else None
    ceiling = limit_c if start_c is None or not start_c > limit_c else float(start_c)
    excess_j = pack_thermal_mass_j_per_k * np.maximum(t - ceiling, 0.0)
    if cooler_tau_s > 0.0:
        lagged, effective = _lag_seconds(len(t), float(cooler_tau_s))
        power = (np.maximum(excess_j - cooling_now_w * lagged, 0.0) / effective).max()
    else:
        power = (excess_j / _seconds(len(t))).max()
    return float(t[k]), k + 1, crossing, float(power)


@functools.cache
def _seconds(n: int) -> NDArray[np.float64]:
    """1, 2, ..., n s as floats (read-only): the same horizon every tick, built once."""
    seconds = np.arange(1, n + 1, dtype=float)
    seconds.flags.writeable = False
    return seconds


@functools.cache
def _lag_seconds(n: int, tau_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(tau (1 - e^(-t/tau)), t - tau (1 - e^(-t/tau))) for t = 1..n s (read-only)."""
    t = _seconds(n)
    lagged = -tau_s * np.expm1(-t / tau_s)
    effective = t - lagged
    for a in (lagged, effective):
        a.flags.writeable = False
    return lagged, effective


class PrecoolAdvisor:
    """Turns each tick's forecast into `Advice`, with hysteresis (module docstring)."""

    def __init__(self, settings: PrecoolSettings, pack_thermal_mass_j_per_k: float) -> None:
        self.settings = settings
        self.pack_thermal_mass_j_per_k = float(pack_thermal_mass_j_per_k)
        self.recommend = False
        self.since_s = -math.inf  # time of the last switch
        self.switches = 0

    def update(
        self,
        temps_c: NDArray[np.float64],
        now_s: float,
        start_c: float | None = None,
        sigma_k: float = 0.0,
        cooling_now_w: float = 0.0,
    ) -> Advice:
        """The advice for a forecast made at `now_s` from `start_c` degC, an estimate of
        1-sigma `sigma_k` (an unknown sigma, NaN, adds no margin), with the cooler taking
        `cooling_now_w` out of the pack now (the forecast is of the pack without it)."""
        s = self.settings
        margin = s.sigma_margin * sigma_k if sigma_k == sigma_k and sigma_k > 0 else 0.0
        start = None if start_c is None else start_c + margin
        peak, peak_in, crossing, power = assess(
            np.asarray(temps_c, dtype=float) + margin, s.limit_c,
            self.pack_thermal_mass_j_per_k, start, s.cooler_tau_s, cooling_now_w,
        )  # fmt: skip
        held_for = now_s - self.since_s
        if not self.recommend:
            want = crossing is not None
            if want and held_for < s.min_off_s:
                want, reason = False, f"limit forecast, off held for {s.min_off_s:g} s"
            elif want:
                reason = f"forecast reaches {s.limit_c:g} degC in {crossing} s"
            else:
                reason = f"forecast peak {peak:.2f} degC below {s.limit_c:g} degC"
        else:
            want = peak >= s.limit_c - s.hysteresis_k
            if not want and held_for < s.min_on_s:
                want, reason = True, f"peak below the band, on held for {s.min_on_s:g} s"
            elif want:
                reason = f"forecast peak {peak:.2f} degC within {s.hysteresis_k:g} K of the limit"
            else:
                reason = f"forecast peak {peak:.2f} degC more than {s.hysteresis_k:g} K below"
        changed = want != self.recommend
        if changed:
            self.recommend, self.since_s = want, now_s
            self.switches += 1
        asked = max(power, s.min_power_w) if want else 0.0
        if margin:
            reason += f" (forecast + {s.sigma_margin:g} sigma of the estimate, {margin:.2f} K)"
        return Advice(  # the forecast's own peak; the crossing and powers are with the margin
            want, changed, s.limit_c, peak - margin, peak_in, crossing, asked, power, reason,
            margin,
        )  # fmt: skip

    def counters(self) -> dict[str, int]:
        """Health view: how often the recommendation switched."""
        return {"precool_switches": self.switches}

    def to_dict(self) -> dict[str, Any]:
        return {
            "recommend": self.recommend,
            "since_s": None if math.isinf(self.since_s) else self.since_s,
            "switches": self.switches,
        }

    def restore(self, d: dict[str, Any]) -> None:
        """Resume a saved state (`to_dict`)."""
        self.recommend = bool(d.get("recommend", False))
        since = d.get("since_s")
        self.since_s = -math.inf if since is None else float(since)
        self.switches = int(d.get("switches", 0))
