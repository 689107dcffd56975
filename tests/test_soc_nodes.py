"""SOC nodes on a shape-preserving curve between the HPPC levels."""

from __future__ import annotations

import numpy as np

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.identification.soc_nodes import pchip_along_soc, with_soc_nodes


def lfp_like_r(soc):
    """A resistance that rises steeply towards empty, as an LFP cell's does (ohm)."""
    return 2.5e-3 * (1.0 + 0.04 / (soc + 0.02) + 0.3 * (soc - 0.5) ** 2)


def test_a_bending_resistance_is_followed_closer_than_by_the_chord():
    """Levels 15 % apart, as the coarse-steps protocol has them: between 0.1 and 0.25 the
    chord overstates R by 3 %, the refined nodes by less than half that."""
    levels = np.array([0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0])
    dense = np.round(np.arange(0.1, 1.0001, 0.05), 6)
    got = pchip_along_soc(levels, lfp_like_r(levels)[:, None], dense)[:, 0]
    fine = np.linspace(0.1, 1.0, 901)
    chord = np.interp(fine, levels, lfp_like_r(levels))
    refined = np.interp(fine, dense, got)
    err_chord = np.max(np.abs(chord / lfp_like_r(fine) - 1.0))
    err_refined = np.max(np.abs(refined / lfp_like_r(fine) - 1.0))
    assert err_chord > 0.03 and err_refined < err_chord / 2  # 3.1 % against 1.4 %


def test_levels_keep_their_values_and_nodes_stay_between_their_neighbours():
    rng = np.random.default_rng(5)
    levels = np.array([0.1, 0.2, 0.35, 0.5, 0.8, 1.0])
    values = rng.uniform(1e-3, 5e-3, (len(levels), 3, 2))
    values[:, 0, 0] = 0.0  # a vanished term: interpolated as it is, not in ln
    values[2, 0, 0] = 1e-4
    dense = np.round(np.arange(0.1, 1.0001, 0.05), 6)
    got = pchip_along_soc(levels, values, dense)
    at_levels = np.isin(dense, levels)
    assert np.allclose(got[at_levels], values, rtol=1e-12, atol=0)
    k = np.searchsorted(levels, dense, side="right").clip(1, len(levels) - 1)
    lo = np.minimum(values[k - 1], values[k]) * (1 - 1e-12)
    hi = np.maximum(values[k - 1], values[k]) * (1 + 1e-12)
    assert np.all((got >= lo) & (got <= hi))  # monotone between levels: no overshoot


def test_a_cell_keeps_its_levels_and_gains_nodes():
    cell = load_cell_parameters(bundled("cells/lfp-20ah-representative.yaml"))
    dense = with_soc_nodes(cell, 0.05)
    assert len(dense.soc_axis) > len(cell.soc_axis)
    assert set(cell.soc_axis.tolist()) <= set(dense.soc_axis.tolist())
    for s in cell.soc_axis:
        for t in (15.0, 35.0):
            assert np.allclose(dense.rc_at(s, t, 30.0)[0], cell.rc_at(s, t, 30.0)[0], rtol=1e-6)
    assert with_soc_nodes(dense, 0.05).soc_axis.tolist() == dense.soc_axis.tolist()
