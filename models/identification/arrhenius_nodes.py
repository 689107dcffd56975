"""Temperature nodes between the tested temperatures, placed on Arrhenius curves.

HPPC tests come 10 K apart; resistances and time constants of a cell follow Arrhenius
(ln R linear in 1/T) and fall by ~30-40 % over those 10 K, while the TECM interpolates
its tables linearly in temperature. Linear interpolation of a convex curve overstates R
between the nodes (by ~1 % mid-way at 15-25 C, ~0.05 mOhm on a 20 Ah LFP cell, a few mV at
4C). Writing intermediate nodes on the Arrhenius curve through each pair of neighbours
keeps the file format and the lookup unchanged and makes the linear interpolation follow
the physical shape to within ~0.03 %.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from numpy.typing import NDArray

from ..cell.params import CellParameters
from ..units import KELVIN

DEFAULT_STEP_K = 2.5
DECIMALS = 9  # parameters are written to 1e-9 (ohm, farad, ampere)


def round_kept_positive(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """`values` rounded to `DECIMALS`, a positive value that would round to zero kept at
    the smallest written step (a slow branch that vanished can have R2 below 1e-9 ohm,
    and a zero is not a valid parameter)."""
    v = np.asarray(values, dtype=float)
    out = np.round(v, DECIMALS)
    return np.where((v > 0) & (out <= 0), 10.0**-DECIMALS, out)


def dense_axis(temps_c: NDArray[np.float64], step_k: float = DEFAULT_STEP_K) -> NDArray[np.float64]:
    """The tested temperatures with evenly spaced nodes (at most `step_k` apart) between."""
    out = [float(temps_c[0])]
    for a, b in itertools.pairwise(temps_c):
        n = max(int(np.ceil((b - a) / step_k - 1e-9)), 1)
        out += np.linspace(a, b, n + 1)[1:].tolist()
    return np.round(np.array(out), 6)


def arrhenius_interp(
    temps_c: NDArray[np.float64], values: NDArray[np.float64], axis: int, dense_c: NDArray
) -> NDArray[np.float64]:
    """`values` at `dense_c` along `axis`: ln(value) linear in 1/T between neighbours where
    both are positive, plain linear interpolation elsewhere (zero-valued terms)."""
    v = np.moveaxis(np.asarray(values, dtype=float), axis, -1)
    inv_t, inv_d = 1.0 / (temps_c + KELVIN), 1.0 / (dense_c + KELVIN)
    k = np.clip(np.searchsorted(temps_c, dense_c, side="right") - 1, 0, len(temps_c) - 2)
    f = (inv_d - inv_t[k]) / (inv_t[k + 1] - inv_t[k])
    lo, hi = v[..., k], v[..., k + 1]
    positive = (lo > 0) & (hi > 0)
    log_lo, log_hi = np.log(np.where(positive, lo, 1.0)), np.log(np.where(positive, hi, 1.0))
    log_mix = np.exp(log_lo * (1 - f) + log_hi * f)
    f_lin = (dense_c - temps_c[k]) / (temps_c[k + 1] - temps_c[k])
    out = np.where(positive, log_mix, lo * (1 - f_lin) + hi * f_lin)
    return np.moveaxis(out, -1, axis)


def with_arrhenius_nodes(cell: CellParameters, step_k: float = DEFAULT_STEP_K) -> CellParameters:
    """`cell` with its RC parameters on a temperature axis refined by `dense_axis`; the
    tested nodes keep their values, OCV (linear in T via dOCV/dT) is left as it is."""
    temps = cell.temp_axis_c
    if len(temps) < 2:
        return cell
    dense = dense_axis(temps, step_k)
    tables = {
        k: round_kept_positive(arrhenius_interp(temps, v, 1, dense)) for k, v in cell.tables.items()
    }
    bv = {
        k: round_kept_positive(arrhenius_interp(temps, v, 1, dense))
        for k, v in cell.butler_volmer.items()
    }
    return dataclasses.replace(cell, temp_axis_c=dense, tables=tables, butler_volmer=bv)
