"""TECM against an independent implementation: PyBaMM's Thevenin 2-RC model (IDAKLU DAE).

The mapping between the two (heat of the RC branches, jig as ambient, signs) is explained
in packtherm.models.reference.thevenin. Needs the `reference` extra (pybamm).
"""

from __future__ import annotations

import numpy as np
import pytest
from cell_factory import constant_cell, dynamic_profile

from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN

pybamm = pytest.importorskip("pybamm", reason="PyBaMM not installed (pip install '.[reference]')")

from packtherm.models.reference.thevenin import build_thevenin, solve_thevenin  # noqa: E402

pytestmark = pytest.mark.physics

R0, R1, C1, R2, C2 = 2e-3, 1e-3, 10_000.0, 1.5e-3, 200_000.0
OCV_AT_0, OCV_SLOPE = 3.0, 0.4
DOCV_DT = -1.5e-4


@pytest.mark.parametrize("cooling_w_per_k", [0.0, 0.5])
def test_tecm_matches_pybamm_thevenin_over_one_hour(cooling_w_per_k):
    t, i = dynamic_profile()
    temp0_k = 25.0 + KELVIN
    soc0 = 0.85
    cell = constant_cell(
        r0=R0, r1=R1, r2=R2, c1=C1, c2=C2,
        ocv_at_0=OCV_AT_0, ocv_slope_v=OCV_SLOPE, docv_dt_v_per_k=DOCV_DT,
    )  # fmt: skip
    model = Tecm(cell, PackLayout(1, 1), cooling_w_per_k=cooling_w_per_k)
    ours = model.simulate(t, i, model.rest_state(soc0, 25.0), temp0_k, hold="linear")

    sim = build_thevenin(
        t, i,
        r0_ohm=R0, r1_ohm=R1, c1_f=C1, r2_ohm=R2, c2_f=C2,
        ocv_v=lambda soc: OCV_AT_0 + OCV_SLOPE * soc,
        docv_dt_v_per_k=DOCV_DT,
        capacity_ah=cell.capacity_ah,
        thermal_mass_j_per_k=cell.thermal_mass_j_per_k,
        cooling_w_per_k=cooling_w_per_k,
        initial_soc=soc0,
        initial_temp_k=temp0_k,
    )  # fmt: skip
    ref = solve_thevenin(sim, t)

    rise_k = ours.temp_k[-1] - temp0_k
    assert rise_k > 2.0  # the profile really heats the cell, so the comparison means something
    assert np.max(np.abs(ours.soc - ref["soc"])) < 1e-7  # solver tolerance
    assert np.max(np.abs(ours.voltage_v[1:] - ref["voltage_v"][1:])) < 1e-3
    assert np.max(np.abs(ours.temp_k - ref["temp_k"])) < 0.01
