"""Physical constants and the Arrhenius law, in one place for every model and tool.

SI throughout: temperatures in kelvin inside the models (`KELVIN` converts degC at the
edges), energies in J/mol, speeds in m/s (`KMH_PER_MPS` converts km/h at the edges).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

KELVIN = 273.15  # 0 degC in kelvin
GAS_CONSTANT_J_PER_MOLK = 8.314462618  # CODATA 2018, exact
FARADAY_C_PER_MOL = 96485.33212  # CODATA 2018, exact
T_REF_K = 298.15  # 25 degC, the reference temperature of the Arrhenius factors
KMH_PER_MPS = 3.6  # 1 m/s in km/h


def accel_from_speed_mps2(speed_kmh: Any, prev_speed_kmh: Any, dt_s: Any) -> Any:
    """(v_k - v_(k-1)) / dt in m/s2, from speeds in km/h: the backward difference a logger
    computes, which is what a drive log's `accel_mps2` holds (floats or arrays)."""
    return (speed_kmh - prev_speed_kmh) / KMH_PER_MPS / dt_s


def arrhenius_factor(
    activation_energy_j_per_mol: float,
    temp_k: Any,
    ref_temp_k: float = T_REF_K,
    exp: Callable[[Any], Any] = np.exp,
) -> Any:
    """exp(Ea / R (1/T_ref - 1/T)): a rate constant at T relative to T_ref (> 1 when warmer).

    A resistance that follows Arrhenius scales as the inverse. `exp` lets a symbolic
    backend (PyBaMM's `pybamm.exp`) evaluate the same law on its expression trees.
    """
    return exp(
        activation_energy_j_per_mol / GAS_CONSTANT_J_PER_MOLK * (1.0 / ref_temp_k - 1.0 / temp_k)
    )
