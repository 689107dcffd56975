"""What a quantised sensor can tell about hA: the consistent factors and the minimax bound."""

from __future__ import annotations

import numpy as np
import pytest
from cell_factory import dynamic_profile

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.estimation.consistency import cooling_consistency
from packtherm.models.estimation.sensor import quantise
from packtherm.models.units import KELVIN

CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
PACK = PackLayout(160, 5)
TRUE_HA, GIVEN_HA, AMBIENT_C = 1.0, 0.5, 25.0
MARGIN_K = 0.05  # what the benchmark allows the TECM against the physics


@pytest.fixture(scope="module")
def drive():
    """20 minutes of mild driving (a rise of ~0.8 K, one band edge crossed) of a TECM whose
    hA is twice what the model is given: the case where a 1 degC sensor says little."""
    t, i_cell = dynamic_profile(1200, seed=5)
    i_cell = 0.5 * i_cell
    tecm = Tecm(CELL, PACK, TRUE_HA)
    traj = tecm.simulate(t, i_cell, tecm.rest_state(0.8, AMBIENT_C), AMBIENT_C + KELVIN)
    return t, i_cell * PACK.parallel, traj.temp_k - KELVIN


def analyse(drive, step_k, margin_k=MARGIN_K):
    t, pack_i, truth = drive
    return cooling_consistency(
        CELL, PACK, GIVEN_HA, t, pack_i, np.full(len(t), AMBIENT_C), quantise(truth, step_k),
        0.8, AMBIENT_C, step_k, margin_k,
    )  # fmt: skip


def test_the_true_factor_explains_the_readings_and_far_ones_do_not(drive):
    res = analyse(drive, 1.0, margin_k=0.0)
    assert np.ptp(drive[2]) > 0.6 and np.ptp(quantise(drive[2], 1.0)) == 1.0
    k = int(np.argmin(np.abs(res.factors - TRUE_HA / GIVEN_HA)))
    assert res.factors[k] == pytest.approx(2.0)
    assert res.consistent[k] and res.worst_excess_k[k] < 1e-9  # the same model: exact
    lo, hi = res.consistent_range
    assert lo <= 2.0 <= hi
    assert not res.consistent[0] and not res.consistent[-1]  # x0.25 and x8 are ruled out
    assert res.consistent.sum() == 1  # exactly the truth's model: only its own factor fits


def test_a_finer_sensor_rules_out_more_and_lowers_the_bound(drive):
    coarse, fine = analyse(drive, 1.0), analyse(drive, 0.25)
    lo_c, hi_c = coarse.consistent_range
    lo_f, hi_f = fine.consistent_range
    assert lo_c <= lo_f <= 2.0 <= hi_f <= hi_c and (hi_f - lo_f) < (hi_c - lo_c)
    assert fine.minimax_rmse_k < coarse.minimax_rmse_k
    assert coarse.minimax_rmse_k > 0.0


def test_no_estimate_beats_the_bound_for_every_consistent_factor(drive):
    res = analyse(drive, 1.0)
    ok = res.temp_c[res.consistent]
    a, b = (res.temp_c[np.flatnonzero(res.factors == f)[0]] for f in res.pair)
    assert res.minimax_rmse_k == pytest.approx(0.5 * np.sqrt(np.mean((a - b) ** 2)))
    # the truth itself, the mean and the midrange of the consistent set: each is at least
    # the bound off for one consistent factor
    for estimate in (drive[2], ok.mean(axis=0), 0.5 * (ok.min(axis=0) + ok.max(axis=0))):
        worst = max(float(np.sqrt(np.mean((estimate - x) ** 2))) for x in ok)
        assert worst >= res.minimax_rmse_k - 1e-12


def test_a_margin_admits_more_factors(drive):
    strict, loose = analyse(drive, 1.0, 0.0), analyse(drive, 1.0)
    assert np.all(loose.consistent >= strict.consistent)
    assert loose.consistent.sum() > strict.consistent.sum()


def test_an_unquantised_sensor_is_refused(drive):
    with pytest.raises(ValueError, match="step_k"):
        analyse(drive, 0.0)
