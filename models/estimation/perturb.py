"""A mis-set cell: what an aged or badly identified parameter set looks like to the model.

`r` multiplies every resistance (R0, R1, R2; in Butler-Volmer mode its current-independent
and charge-transfer parts) and divides the capacitances, so the time constants are kept:
the same change the estimator's resistance factor describes (`Tecm.step_many`'s
`r_scale`), so the factor it learns can be checked against 1/r. `capacity` multiplies the
capacity (OCV as a function of SOC kept). The cooling factor belongs to the TECM, not the
cell: the caller multiplies hA.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from packtherm.models.cell.params import CellParameters

_R_TABLES = ("r0_ohm", "r1_ohm", "r2_ohm")
_C_TABLES = ("c1_f", "c2_f")
_R_BV = ("r0_inf_ohm", "r0_ct_ohm", "r1_inf_ohm", "r1_ct_ohm", "r2_inf_ohm", "r2_ct_ohm")


def perturb_cell(cell: CellParameters, r: float = 1.0, capacity: float = 1.0) -> CellParameters:
    """`cell` with resistances x r, capacitances / r and capacity x `capacity`."""
    if not (r > 0 and capacity > 0):
        raise ValueError(f"perturbation factors must be > 0, got r={r}, capacity={capacity}")
    d: dict[str, Any] = cell.to_dict()
    d["capacity_ah"] = cell.capacity_ah * capacity
    for section, r_names in (("tables", _R_TABLES), ("butler_volmer", _R_BV)):
        if section in d:
            for k in r_names:
                d[section][k] = (np.asarray(d[section][k]) * r).tolist()
            for k in _C_TABLES:
                d[section][k] = (np.asarray(d[section][k]) / r).tolist()
    d["name"] = f"{cell.name} (r x{r:g}, capacity x{capacity:g})"
    return CellParameters.from_dict(d, origin="perturbed cell")
