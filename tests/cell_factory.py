"""Cell-parameter sets and current profiles built in code for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from packtherm.models.cell.datasheet import TABLE1_CELL
from packtherm.models.cell.params import CellParameters

SOC = np.array([0.0, 0.5, 1.0])
TEMP_C = np.array([0.0, 25.0, 60.0])
CURRENT_A = np.array([1.0, 60.0])


def constant_cell(
    r0: float = 2e-3,
    r1: float = 1e-3,
    r2: float = 1.5e-3,
    c1: float = 10_000.0,
    c2: float = 200_000.0,
    ocv_at_0: float = 3.0,
    ocv_slope_v: float = 0.4,
    docv_dt_v_per_k: float = -1e-4,
    capacity_ah: float = 20.0,
) -> CellParameters:
    """A table-mode cell with constant R/C, OCV = ocv_at_0 + slope * SOC, constant dOCV/dT.

    The OCV table is independent of temperature so the analytic solutions stay simple.
    """
    shape = (len(SOC), len(TEMP_C), len(CURRENT_A))
    tables = {
        name: np.full(shape, value)
        for name, value in (
            ("r0_ohm", r0),
            ("r1_ohm", r1),
            ("r2_ohm", r2),
            ("c1_f", c1),
            ("c2_f", c2),
        )
    }
    ocv = (ocv_at_0 + ocv_slope_v * SOC)[:, None] * np.ones(len(TEMP_C))[None, :]
    return CellParameters(
        name="constant-test-cell",
        **(TABLE1_CELL.cell_scalars() | {"capacity_ah": capacity_ah}),
        soc_axis=SOC,
        temp_axis_c=TEMP_C,
        current_axis_a=CURRENT_A,
        current_dependence="table",
        tables=tables,
        butler_volmer={},
        ocv_soc_axis=SOC,
        ocv_temp_axis_c=TEMP_C,
        ocv_v=ocv,
        docv_dt_v_per_k=np.full(len(SOC), docv_dt_v_per_k),
    )


def dynamic_profile(seconds: int = 3600, seed: int = 11):
    """One hour of drive-like current at 1 Hz: pulses, regen, rests, within 3C of 20 Ah."""
    rng = np.random.default_rng(seed)
    t = np.arange(seconds + 1, dtype=float)
    i = np.zeros_like(t)
    k = 0
    while k < len(t):
        n = int(rng.integers(5, 90))
        level = rng.choice([0.0, rng.uniform(5, 60), rng.uniform(-40, -5)], p=[0.25, 0.55, 0.2])
        i[k : k + n] = level + rng.normal(0, 2, min(n, len(t) - k))
        k += n
    return t, np.clip(i, -60, 60)
