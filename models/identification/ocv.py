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
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..cell.exact_steps import rc_scan
from .level_fit import LevelFit
from .segments import Run

TIE_DECAY_S = 60.0  # the time constant of the upper end's mismatch along a SOC step
RcLookup = Callable[[NDArray, NDArray, NDArray], NDArray]  # (soc, temp_c, |I|) -> (N, 5)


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
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(SOC, OCV) along `load`, which starts after `upper`'s last sample and ends rested
    at `lower_ocv_v`."""
    n0 = upper.end_index
    idx = np.arange(n0, load.stop)
    i0, i1 = i[idx[:-1]], i[idx[1:]]
    irms = np.sqrt((i0 * i0 + i0 * i1 + i1 * i1) / 3.0)
    p = rc(soc[idx[:-1]], temp_c[idx[:-1]], irms)
    dt = np.diff(t[idx])
    u1 = rc_scan(upper.u_end_v[0], i0, i1, p[:, 1], p[:, 1] * p[:, 3], dt)
    u2 = rc_scan(upper.u_end_v[1], i0, i1, p[:, 2], p[:, 2] * p[:, 4], dt)
    ocv = v[idx[1:]] + i1 * p[:, 0] + u1[1:] + u2[1:]
    s, ts = soc[idx[1:]], t[idx[1:]]
    ocv, s, ts = ocv[1:], s[1:], ts[1:]  # drop the ramp sample at the load's first instant
    d_top = upper.ocv_near(float(s[0])) - ocv[0]
    d_bot = lower_ocv_v - ocv[-1]
    decay = np.exp(-(ts - ts[0]) / TIE_DECAY_S)
    frac = (decay - decay[-1]) / (1.0 - decay[-1])
    return s, ocv + d_bot + (d_top - d_bot) * frac


def fill_points(s: NDArray, ocv: NDArray, step: float = 0.01) -> list[tuple[float, float]]:
    """Points every `step` of SOC strictly inside a pseudo-OCV segment."""
    lo, hi = float(np.min(s)), float(np.max(s))
    grid = np.arange(np.ceil(lo / step + 1e-6), np.floor(hi / step - 1e-6) + 1) * step
    order = np.argsort(s)
    return [(float(g), float(np.interp(g, s[order], ocv[order]))) for g in np.round(grid, 6)]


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
