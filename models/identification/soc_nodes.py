"""SOC nodes between the HPPC levels, placed on a shape-preserving curve through them.

HPPC levels come 5-15 % SOC apart, and an LFP cell's resistances and time constants bend
between them (they rise steeply towards empty), while the TECM interpolates its tables
linearly in SOC. The chord between two levels then overstates R where the curve bends: on
a protocol with levels at 0.25 and 0.1 the cell file read 3.14 mOhm at SOC 0.2 against
2.77 from a protocol with a level there. Writing intermediate nodes on a monotone cubic
(PCHIP) of ln(value) through the levels follows the bend without overshooting any level:
between two levels the value stays between theirs, and a level keeps its own value. The
file format and the lookup are unchanged, as with the temperature nodes
(`arrhenius_nodes`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from ..cell.params import CellParameters
from .arrhenius_nodes import dense_axis, round_kept_positive

DEFAULT_STEP_SOC = 0.05


def pchip_along_soc(
    soc: NDArray[np.float64], values: NDArray[np.float64], dense: NDArray[np.float64]
) -> NDArray[np.float64]:
    """`values` (SOC first) at `dense`: PCHIP of ln(value) where every value along SOC is
    positive, PCHIP of the value itself elsewhere (a term that can be zero)."""
    v = np.asarray(values, dtype=float)
    positive = np.all(v > 0, axis=0)
    logs = PchipInterpolator(soc, np.log(np.where(v > 0, v, 1.0)), axis=0)(dense)
    plain = PchipInterpolator(soc, v, axis=0)(dense)
    return np.where(positive, np.exp(logs), plain)


def with_soc_nodes(cell: CellParameters, step: float = DEFAULT_STEP_SOC) -> CellParameters:
    """`cell` with its RC parameters on an SOC axis refined by `dense_axis` (nodes at most
    `step` apart); the levels keep their values, the OCV (its own axis) is left as it is."""
    soc = cell.soc_axis
    if len(soc) < 3:  # two levels: the chord is all there is to go on
        return cell
    dense = dense_axis(soc, step)
    if len(dense) == len(soc):
        return cell
    tables = {
        k: round_kept_positive(pchip_along_soc(soc, v, dense)) for k, v in cell.tables.items()
    }
    bv = {
        k: round_kept_positive(pchip_along_soc(soc, v, dense))
        for k, v in cell.butler_volmer.items()
    }
    return dataclasses.replace(cell, soc_axis=dense, tables=tables, butler_volmer=bv)
