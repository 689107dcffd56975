"""OCV(SOC, T) from an HPPC log: rested points, filled between them from the SOC steps.

The rested voltage at the start of each level (the asymptote of its relaxation fit) is an
OCV point every ~10 % SOC. LFP's OCV is steep at both ends and, on its plateau, still has
graphite-staging steps of several mV between those points, so the chord between rested
points misdescribes it (by up to ~8 mV near 85 % SOC on the physics reference cell). The
slow SOC-step discharges between levels are therefore used as a pseudo-OCV test over the
whole range: the measured voltage plus the
overpotential the identified TECM predicts for that current (I R0 + U1 + U2, with U1 and
U2 run through the step from the state the level fit left), then corrected so that both
ends meet the rested OCV points exactly: by the lower end's mismatch throughout, plus the
difference of the two ends' mismatches decaying with the time since the step began
(`TIE_DECAY_S`). That difference is the model's error in the step's first minute, where
the electrodes' surface starts to lag their bulk (diffusion builds up over ~1 min,
whatever the current); spread linearly over the step, as before, it carried tens of mV
from the steep end of charge into the plateau below (9 mV mean over SOC 0.9-0.97 at
25 C on the physics cell; 0.5 mV decaying).

Under a sustained current the particles' surface, which sets the voltage, runs ahead of
their bulk, which the coulomb count gives: the voltage at bulk SOC s is the OCV at
s - delta, delta building up to (current / capacity) x tau. No RC branch can describe
that: its voltage is OCV(s) - OCV(s - delta), which follows the OCV's slope, steep at
graphite's staging steps and nearly zero between them. So each pseudo-OCV value is placed
at the surface SOC, x = s - (s_f - s), s_f being s through a first-order lag of time
constant tau (`surface_soc`; exact for a linear SOC over each sample, either current
direction). tau is a diffusion time and slows as the cell cools: `SOC_LAG_25C_S` at
25 C, x `SOC_LAG_Q10` per 10 K colder. Measured on the physics cell over six HPPC
protocols (README, "Other labs' HPPC protocols"): 30 s and 1.5 took the drives on every
target from 48 to 58 of 66, and the held-out protocol's stayed 11 of 11.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..cell.exact_steps import rc_scan
from .level_types import LevelFit
from .segments import Run

TIE_DECAY_S = 60.0  # the time constant of the upper end's mismatch along a SOC step
SOC_LAG_25C_S = 30.0  # how far the particles' surface SOC runs ahead of the bulk, at 25 C
SOC_LAG_Q10 = 1.5  # ... times this per 10 K colder (diffusion slows)
RcLookup = Callable[[NDArray, NDArray, NDArray], NDArray]  # (soc, temp_c, |I|) -> (N, 5)


def soc_lag_s(temp_c: float, lag_25c_s: float = SOC_LAG_25C_S) -> float:
    """The surface-bulk SOC lag time constant at `temp_c` (0 when `lag_25c_s` is 0)."""
    return lag_25c_s * SOC_LAG_Q10 ** ((25.0 - temp_c) / 10.0)


def surface_soc(t: NDArray, soc: NDArray, tau_s: float) -> NDArray[np.float64]:
    """The particles' surface SOC for a bulk `soc` that starts at rest: s - (s_f - s), s_f
    being `soc` through a first-order lag of `tau_s` (linear between samples)."""
    soc = np.asarray(soc, dtype=float)
    if tau_s <= 0.0 or len(soc) < 2:
        return soc
    dt = np.diff(np.asarray(t, dtype=float))
    lagged = rc_scan(float(soc[0]), soc[:-1], soc[1:], 1.0, tau_s, dt)
    return 2.0 * soc - lagged


def pseudo_ocv(
    t: NDArray,
    i: NDArray,
    v: NDArray,
    soc: NDArray,
    temp_c: NDArray,
    load: Run,
    upper: LevelFit,
    lower_ocv_v: float,
    rc: RcLookup,
    lag_25c_s: float = SOC_LAG_25C_S,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(surface SOC, OCV) along `load`, which starts after `upper`'s last sample and ends
    rested at `lower_ocv_v`; values beyond the rested end's SOC are left out."""
    n0 = upper.end_index
    idx = np.arange(n0, load.stop)
    i0, i1 = i[idx[:-1]], i[idx[1:]]
    irms = np.sqrt((i0 * i0 + i0 * i1 + i1 * i1) / 3.0)
    p = rc(soc[idx[:-1]], temp_c[idx[:-1]], irms)
    dt = np.diff(t[idx])
    u1 = rc_scan(upper.u_end_v[0], i0, i1, p[:, 1], p[:, 1] * p[:, 3], dt)
    u2 = rc_scan(upper.u_end_v[1], i0, i1, p[:, 2], p[:, 2] * p[:, 4], dt)
    ocv = v[idx[1:]] + i1 * p[:, 0] + u1[1:] + u2[1:]
    tau = soc_lag_s(float(np.mean(temp_c[idx])), lag_25c_s)
    x = surface_soc(t[idx], soc[idx], tau)[1:]
    ocv, x, ts = ocv[1:], x[1:], t[idx[2:]]  # drop the ramp sample at the load's first instant
    s_end = float(soc[idx[-1]])
    order = np.argsort(x, kind="stable")
    d_top = upper.ocv_near(float(x[0])) - ocv[0]
    d_bot = lower_ocv_v - float(np.interp(s_end, x[order], ocv[order]))
    decay = np.exp(-(ts - ts[0]) / TIE_DECAY_S)
    frac = (decay - decay[-1]) / (1.0 - decay[-1])
    keep = (x - s_end) * (x[0] - s_end) >= 0.0  # on the step's side of the rested end
    return x[keep], (ocv + d_bot + (d_top - d_bot) * frac)[keep]


def inner_grid(lo: float, hi: float, step: float) -> NDArray[np.float64]:
    """The multiples of `step` strictly between `lo` and `hi`, rounded to 1e-6."""
    return np.round(np.arange(np.ceil(lo / step + 1e-6), np.floor(hi / step - 1e-6) + 1) * step, 6)


def fill_points(s: NDArray, ocv: NDArray, step: float = 0.01) -> list[tuple[float, float]]:
    """Points every `step` of SOC strictly inside a pseudo-OCV segment."""
    order = np.argsort(s)
    grid = inner_grid(float(np.min(s)), float(np.max(s)), step)
    return [(float(g), float(np.interp(g, s[order], ocv[order]))) for g in grid]


def ocv_table(
    points: dict[float, list[tuple[float, float]]], soc_axis: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """OCV on (soc_axis x temperatures) from per-temperature points, and dOCV/dT per SOC.

    dOCV/dT is the least-squares slope across temperatures (zero with one temperature).
    """
    temps = np.array(sorted(points))
    table = np.empty((len(soc_axis), len(temps)))
    for b, temp in enumerate(temps):
        pts = sorted(points[float(temp)])
        xs = np.array([p[0] for p in pts])
        ys = np.array([p[1] for p in pts])
        table[:, b] = np.interp(soc_axis, xs, ys)
    docv = np.polyfit(temps, table.T, 1)[0] if len(temps) > 1 else np.zeros(len(soc_axis))
    return temps, table, docv


def rested_table(
    points: list[tuple[int, float, float]], n_soc: int, temps: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """OCV at (SOC node, grid temperature) and dOCV/dT per node from rested points
    (node, cell temperature at rest, OCV): a straight line in temperature per node, so a
    cell that rests warmer than its chamber is corrected to the grid temperature."""
    table = np.empty((n_soc, len(temps)))
    docv = np.zeros(n_soc)
    for a in range(n_soc):
        pts = [(t, v) for k, t, v in points if k == a]
        if not pts:
            raise ValueError(f"no rested point at SOC node {a}")
        ts = np.array([p[0] for p in pts])
        vs = np.array([p[1] for p in pts])
        if np.ptp(ts) > 1.0:
            docv[a], icpt = np.polyfit(ts, vs, 1)
            table[a] = icpt + docv[a] * temps
        else:
            table[a] = np.mean(vs)
    return table, docv


def sweep_ocv(
    time_s: NDArray,
    current_a: NDArray,
    voltage_v: NDArray,
    soc: NDArray,
    step: float = 0.01,
    trim_soc: float = 0.02,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(SOC grid, pseudo-OCV, half the charge-discharge gap) from a low-rate OCV test.

    The pseudo-OCV at each SOC is the mean of the discharge and the charge voltage there:
    at a low rate the overpotential is nearly the same on both sweeps with opposite sign,
    so it cancels to first order; half the gap is that overpotential (a quality figure).
    The grid spans, every `step` of SOC, the range both sweeps cover less `trim_soc` at
    each end: there a sweep has just started (its overpotential is still building up) or
    the OCV is so curved that the two sweeps' SOC lag no longer cancels (on the physics
    cell the mean is 11 mV above the rested OCV at SOC 1). Raises ValueError
    naming the column if the log is not such a test.
    """
    if np.any(np.diff(time_s) <= 0):
        row = int(np.nonzero(np.diff(time_s) <= 0)[0][0]) + 3
        raise ValueError(f"row {row}, column time_s: time does not increase")
    sweeps = []
    for sign, what in ((1.0, "discharge"), (-1.0, "charge")):
        on = sign * current_a > 0
        if np.count_nonzero(on) < 3:
            raise ValueError(
                f"column current_a: no {what} part (an OCV test discharges, then charges)"
            )
        sweeps.append((soc[on], voltage_v[on]))
    lo = max(float(np.min(s)) for s, _ in sweeps) + trim_soc
    hi = min(float(np.max(s)) for s, _ in sweeps) - trim_soc
    if hi - lo < 2 * step:
        raise ValueError("column soc_pct: the discharge and the charge cover no common SOC range")
    grid = np.round(np.arange(np.ceil(lo / step - 1e-6), np.floor(hi / step + 1e-6) + 1) * step, 6)
    volts = []
    for s, v in sweeps:
        order = np.argsort(s, kind="stable")
        volts.append(np.interp(grid, s[order], v[order]))
    v_dis, v_chg = volts
    return grid, 0.5 * (v_dis + v_chg), 0.5 * (v_chg - v_dis)
