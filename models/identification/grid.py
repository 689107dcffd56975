"""Map scattered per-pulse values onto the parameter grid, and fit the Butler-Volmer shape.

A pulse measures a parameter at its own SOC and temperature, not at a grid node (the SOC
falls by up to 2 % over a level's pulses, and the cell warms). The TECM interpolates its
tables bilinearly (clamped), so each measurement is a known linear combination of the
nodes around it; solving those equations by least squares gives node values that
reproduce the measurements through the TECM's own interpolation. Nodes with no
measurement near them (a failed pulse, a missing level) are expressed as the linear
interpolation along SOC of their supported neighbours, so they are filled, and reported.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, lsq_linear

from ..cell.params import butler_volmer_factor_many

# total hat weight below which a node counts as unmeasured: at least half a pulse near it.
# At 0.3 two pulses that drifted 17 % of the way from the next level (a level whose own
# pulses all failed) made a node 'measured', and the least squares put it at its bound
# (long-pulses, SOC 0.1, 80 A: 0.25 mOhm against 2.36 at 40 A)
MIN_SUPPORT = 0.5


def _hat(axis: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Clamped linear-interpolation weights (len(x), len(axis))."""
    w = np.zeros((len(x), len(axis)))
    if len(axis) == 1:
        w[:, 0] = 1.0
        return w
    xc = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, xc, side="right") - 1, 0, len(axis) - 2)
    f = (xc - axis[i]) / (axis[i + 1] - axis[i])
    rows = np.arange(len(x))
    w[rows, i] = 1.0 - f
    w[rows, i + 1] += f
    return w


def fit_grid(
    soc_axis: NDArray[np.float64],
    temp_axis: NDArray[np.float64],
    soc: NDArray[np.float64],
    temp_c: NDArray[np.float64],
    values: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Node values (n_soc, n_temp) reproducing `values` at (soc, temp_c); and a filled mask."""
    ns, nt = len(soc_axis), len(temp_axis)
    ws, wt = _hat(soc_axis, soc), _hat(temp_axis, temp_c)
    w = (ws[:, :, None] * wt[:, None, :]).reshape(len(soc), ns * nt)
    support = w.sum(axis=0).reshape(ns, nt)
    filled = support < MIN_SUPPORT
    # P maps the supported node values to all nodes (interpolation along SOC per temp)
    supported = [(a, b) for b in range(nt) for a in range(ns) if not filled[a, b]]
    col = {node: k for k, node in enumerate(supported)}
    p = np.zeros((ns * nt, len(supported)))
    for b in range(nt):
        have = [a for a in range(ns) if not filled[a, b]]
        if not have:
            raise ValueError(f"no usable pulse at {temp_axis[b]:g} C")
        for a in range(ns):
            row = a * nt + b
            if not filled[a, b]:
                p[row, col[(a, b)]] = 1.0
                continue
            xs = soc_axis[have]
            for k, wk in zip(have, _hat(xs, np.array([soc_axis[a]]))[0], strict=True):
                if wk:
                    p[row, col[(k, b)]] += wk
    # bounded least squares: a node seen only weakly (pulses far from it in SOC or T) must
    # not swing to a non-physical value to fit noise at its neighbours
    lo, hi = 0.2 * float(np.min(values)), 5.0 * float(np.max(values))
    g = lsq_linear(w @ p, values, bounds=(lo, hi)).x
    return (p @ g).reshape(ns, nt), filled


def fit_butler_volmer(
    current_a: NDArray[np.float64], r_ohm: NDArray[np.float64]
) -> tuple[tuple[float, float, float], float]:
    """(R_inf, R_ct, I_ref) of R(I) = R_inf + R_ct asinh(x)/x, x = I/I_ref; max rel. residual.

    Fitted on relative error, bounded so every term stays physical (R_inf > 0, R_ct >= 0). A
    resistance that does not fall with current gets R_ct = 0 (constant).
    """
    i = np.asarray(current_a, dtype=float)
    r = np.asarray(r_ohm, dtype=float)
    i_max = float(i.max())
    if len(i) < 3 or r[-1] >= r[0]:
        return (float(np.mean(r)), 0.0, i_max), float(np.max(np.abs(r / np.mean(r) - 1.0)))

    def res(x):
        return (x[0] + x[1] * butler_volmer_factor_many(i / x[2])) / r - 1.0

    starts = [
        [0.7 * r.min(), 0.5 * r.max(), i_max],
        [0.3 * r.min(), r.max(), 0.5 * i_max],
        [0.9 * r.min(), 0.3 * r.max(), 3.0 * i_max],
    ]
    lo = [1e-3 * r.min(), 0.0, 0.01 * i_max]
    hi = [2.0 * r.max(), 20.0 * r.max(), 100.0 * i_max]
    best = None
    for x0 in starts:
        sol = least_squares(res, x0, bounds=(lo, hi), x_scale=[r.min(), r.min(), i_max])
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    return (float(best.x[0]), float(best.x[1]), float(best.x[2])), float(np.max(np.abs(best.fun)))
