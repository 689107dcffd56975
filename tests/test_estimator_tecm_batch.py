"""`Tecm.step_many` (the filter's process model) is `Tecm.step`, state by state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cell_factory import constant_cell
from hypothesis import given, settings
from hypothesis import strategies as st

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.exact_steps import rc_step, rc_step_scaled
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.estimation import perturb_cell
from packtherm.models.units import KELVIN

CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
FIELDS = (
    "soc",
    "u_rc1_v",
    "u_rc2_v",
    "temp_k",
    "voltage_v",
    "heat_w",
    "heat_irrev_w",
    "heat_rev_w",
)


def _states(rng, n):
    return (
        rng.uniform(0.02, 0.98, n),
        rng.normal(0.0, 0.02, n),
        rng.normal(0.0, 0.02, n),
        rng.uniform(270.0, 325.0, n),
    )


@pytest.mark.parametrize("cooling", [0.0, 0.8])
@pytest.mark.parametrize("cell", [CELL, constant_cell()], ids=["bv-bundled", "table"])
@pytest.mark.parametrize("rms", [None, 37.0])
def test_each_state_equals_tecm_step(cell, cooling, rms):
    model = Tecm(cell, PackLayout(1, 1), cooling)
    soc, u1, u2, temp = _states(np.random.default_rng(3), 15)
    res = model.step_many(soc, u1, u2, temp, 30.0, -45.0, 1.3, 301.0, rms)
    for k in range(len(soc)):
        ref = model.step(TecmState(soc[k], u1[k], u2[k], temp[k], 30.0), -45.0, 1.3, 301.0, rms)
        for f in FIELDS:
            assert getattr(res, f)[k] == pytest.approx(getattr(ref, f), rel=1e-12, abs=1e-12), f
        assert res.flags[k] == ref.flags


@pytest.mark.parametrize("cooling", [0.0, 0.8])
def test_scale_factors_are_a_perturbed_cell_and_a_scaled_ha(cooling):
    """r_scale x R, C / r_scale, cooling_scale x hA: the same as `step` of such a cell."""
    rng = np.random.default_rng(5)
    n = 9
    _, u1, u2, _ = _states(rng, n)
    scale = rng.uniform(0.6, 1.6, n)
    cool = rng.uniform(0.3, 3.0, n)
    soc, temp = np.full(n, 0.63), np.full(n, 296.0)
    model = Tecm(CELL, PackLayout(1, 1), cooling)
    for params_at in (None, (0.63, 296.0)):
        res = model.step_many(
            soc, u1, u2, temp, 12.0, 55.0, 1.0, 290.0, None, scale, cool, params_at
        )
        for k in range(n):
            ref_model = Tecm(perturb_cell(CELL, r=scale[k]), PackLayout(1, 1), cooling * cool[k])
            ref = ref_model.step(TecmState(0.63, u1[k], u2[k], 296.0, 12.0), 55.0, 1.0, 290.0)
            for f in FIELDS:
                got = getattr(res, f)[k]
                assert got == pytest.approx(getattr(ref, f), rel=1e-10, abs=1e-12), (f, params_at)


def test_shared_lookups_ignore_each_states_own_point():
    """params_at: one lookup for all, so two states differing only in T get the same R."""
    model = Tecm(CELL, PackLayout(1, 1))
    n = 2
    temp = np.array([285.0, 305.0])
    zeros = np.zeros(n)
    own = model.step_many(np.full(n, 0.5), zeros, zeros, temp, 40.0, 40.0, 1.0, 295.0)
    shared = model.step_many(
        np.full(n, 0.5), zeros, zeros, temp, 40.0, 40.0, 1.0, 295.0,
        params_at=(0.5, 295.0), ocv_temp_k=295.0,
    )  # fmt: skip
    assert own.heat_irrev_w[0] > own.heat_irrev_w[1]  # colder cell, higher R
    assert shared.heat_irrev_w[0] == pytest.approx(shared.heat_irrev_w[1], rel=1e-14)
    assert shared.voltage_v[0] == pytest.approx(shared.voltage_v[1], abs=1e-14)


def test_ocv_at_one_temperature_equals_the_bilinear_lookup():
    soc = np.linspace(-0.05, 1.05, 57)
    for temp_c in (-30.0, 14.2, 25.0, 37.7, 80.0):
        want = CELL.ocv_at_many(soc, np.full(len(soc), temp_c))
        assert np.max(np.abs(CELL.ocv_at_one_temp(soc, temp_c) - want)) < 1e-13


@settings(max_examples=60)
@given(
    u0=st.floats(-0.1, 0.1),
    scale=st.floats(0.2, 5.0),
    i0=st.floats(-80, 80),
    i1=st.floats(-80, 80),
    r=st.floats(1e-5, 5e-3),
    tau=st.floats(0.3, 3000.0),
    dt=st.floats(0.05, 20.0),
)
def test_scaled_branch_is_the_branch_of_the_scaled_resistor(u0, scale, i0, i1, r, tau, dt):
    c = tau / r
    u_want, sq_want = rc_step(u0, i0, i1, scale * r, c / scale, dt)
    u_got, sq_got = rc_step_scaled(np.array([u0]), i0, i1, r, c, dt, np.array([scale]))
    assert u_got[0] == pytest.approx(u_want, rel=1e-9, abs=1e-12)
    # both paths round differently where the closed form cancels (dt << tau): compare to
    # the size of its terms, B^2 max(dt, tau) with B = R (i0 + |di| tau / dt); the cross
    # term comes from a 1 V free decay, so it is good to rounding of that, times u0
    b = abs(u0) + scale * r * (abs(i0) + abs(i1 - i0) * (1.0 + tau / dt))
    tol = 1e-13 * (b * b + abs(u0)) * max(dt, tau)
    assert sq_got[0] == pytest.approx(sq_want, rel=1e-9, abs=tol)


def test_perturbed_cell_scales_resistances_capacitances_and_capacity():
    p = perturb_cell(CELL, r=1.3, capacity=0.9)
    for soc, temp, cur in ((0.2, 15.0, 5.0), (0.8, 40.0, 80.0)):
        (r0, r1, r2, c1, c2), _ = CELL.rc_at(soc, temp, cur)
        (q0, q1, q2, d1, d2), _ = p.rc_at(soc, temp, cur)
        assert (q0 / r0, q1 / r1, q2 / r2) == pytest.approx((1.3, 1.3, 1.3), rel=1e-12)
        assert (d1 / c1, d2 / c2) == pytest.approx((1 / 1.3, 1 / 1.3), rel=1e-12)
        assert q1 * d1 == pytest.approx(r1 * c1, rel=1e-12)  # time constants kept
    assert p.capacity_ah == pytest.approx(0.9 * CELL.capacity_ah)
    assert p.ocv_at(0.5, 25.0) == CELL.ocv_at(0.5, 25.0)
    with pytest.raises(ValueError, match="factors"):
        perturb_cell(CELL, r=0.0)


def test_step_many_insulated_conserves_energy():
    """Insulated: m c dT equals the heat made over the step, for every state."""
    model = Tecm(CELL, PackLayout(1, 1))
    soc, u1, u2, temp = _states(np.random.default_rng(9), 7)
    res = model.step_many(soc, u1, u2, temp, -20.0, 70.0, 2.0, 250.0, r_scale=1.2)
    mc = CELL.thermal_mass_j_per_k
    assert np.allclose(mc * (res.temp_k - temp), res.heat_w * 2.0, rtol=1e-9, atol=1e-9)
    charge = 7 * 25.0 * 2.0 / (3600 * CELL.capacity_ah)  # mean current 25 A for 2 s
    assert math.isclose(float(np.sum(res.soc - soc)), -charge, rel_tol=1e-9)
    assert KELVIN == 273.15
