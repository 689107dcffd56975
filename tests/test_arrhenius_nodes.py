"""Temperature nodes on Arrhenius curves between the tested temperatures."""

from __future__ import annotations

import numpy as np

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.identification.arrhenius_nodes import (
    arrhenius_interp,
    dense_axis,
    with_arrhenius_nodes,
)
from packtherm.models.units import KELVIN, arrhenius_factor


def test_dense_axis_keeps_the_tested_temperatures_and_fills_at_most_step_apart():
    axis = dense_axis(np.array([15.0, 25.0, 35.0, 45.0]), 2.5)
    assert axis.tolist() == [15.0 + 2.5 * k for k in range(13)]
    uneven = dense_axis(np.array([0.0, 7.0, 10.0]), 2.5)
    assert {0.0, 7.0, 10.0} <= set(uneven.tolist()) and np.max(np.diff(uneven)) <= 2.5


def test_an_arrhenius_resistance_is_exact_at_the_new_nodes():
    temps = np.array([15.0, 25.0, 35.0])
    r = lambda t_c: 1e-3 / arrhenius_factor(40e3, t_c + KELVIN)  # noqa: E731
    dense = dense_axis(temps, 2.5)
    got = arrhenius_interp(temps, r(temps)[None, :], 1, dense)[0]
    assert np.allclose(got, r(dense), rtol=1e-12)
    # plain linear interpolation overstates R mid-way by about 1 %
    assert np.interp(20.0, temps, r(temps)) / r(20.0) - 1 > 0.008


def test_zero_terms_interpolate_linearly_and_cells_keep_tested_nodes():
    temps = np.array([15.0, 25.0])
    got = arrhenius_interp(temps, np.array([[0.0, 2.0]]), 1, np.array([15.0, 20.0, 25.0]))
    assert got[0].tolist() == [0.0, 1.0, 2.0]
    cell = load_cell_parameters(bundled("cells/lfp-20ah-representative.yaml"))
    dense = with_arrhenius_nodes(cell)
    for t in cell.temp_axis_c:
        for s in (0.15, 0.5, 0.95):
            assert np.allclose(dense.rc_at(s, t, 30.0)[0], cell.rc_at(s, t, 30.0)[0], rtol=1e-6)
    assert len(dense.temp_axis_c) > len(cell.temp_axis_c)
