"""Plausibility numbers of the physics reference cell: capacity against C-rate, 10 s pulse
resistance against temperature, current and SOC, and dOCV/dT against SOC.

`packtherm reference sanity` prints them; the tests hold them to published bands.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import dfn
from .parameters import CAPACITY_AH, entropic_coefficient_v_per_k
from .physics import BASE, Physics

C_RATES = (0.05, 0.5, 1.0, 2.0, 3.0)
TEMPS_C = (15.0, 25.0, 35.0, 45.0)
PULSE_C_RATES = (0.5, 1.0, 2.0, 3.0)
PULSE_SOC = (0.1, 0.2, 0.5, 0.8, 0.9)
SOC = (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)


def sanity_numbers(kind: str = dfn.DEFAULT_MODEL, physics: str | Physics = BASE) -> dict[str, Any]:
    """capacity[C-rate] = (Ah, Wh) at 25 degC; resistance[(T, C-rate)] = (R at 1 ms, R at
    10 s) at SOC 0.5; resistance_soc[(T, SOC)] = R at 10 s of a 1C pulse; entropic[SOC]."""
    capacity = {r: dfn.capacity_test_ah(r, kind=kind, physics=physics) for r in C_RATES}
    resistance = {
        (temp, rate): dfn.pulse_resistance_ohm(rate * CAPACITY_AH, temp, kind=kind, physics=physics)
        for temp in TEMPS_C
        for rate in PULSE_C_RATES
    }
    resistance_soc = {
        (temp, soc): dfn.pulse_resistance_ohm(
            CAPACITY_AH, temp, soc=soc, kind=kind, physics=physics
        )[1]
        for temp in TEMPS_C
        for soc in PULSE_SOC
    }
    soc = np.asarray(SOC)
    return {
        "capacity": capacity,
        "resistance": resistance,
        "resistance_soc": resistance_soc,
        "entropic": dict(zip(SOC, entropic_coefficient_v_per_k(soc, physics), strict=True)),
    }
