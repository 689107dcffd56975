"""TECM against closed-form solutions and conservation of energy and charge."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cell_factory import constant_cell

from packtherm.models.cell.flags import Flag
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN

R0, R1, R2, C1, C2 = 2e-3, 1e-3, 1.5e-3, 10_000.0, 200_000.0
T_AMB_K = 25.0 + KELVIN


def run_steps(model, state, currents, dt, hold="zoh", ambient_k=T_AMB_K):
    out = []
    for i in currents:
        r = model.step(state, i, dt, ambient_k, hold=hold)
        state = r.state
        out.append(r)
    return out


@pytest.mark.parametrize("dt", [1.0, 0.1, 7.3])
def test_constant_current_matches_closed_form_rc_and_ohmic_drop(dt):
    cell = constant_cell(r0=R0, r1=R1, r2=R2, c1=C1, c2=C2, ocv_at_0=3.0, ocv_slope_v=0.4)
    model = Tecm(cell, PackLayout(1, 1))
    current = 40.0
    soc0 = 0.9
    n = round(600.0 / dt)
    steps = run_steps(model, model.rest_state(soc0, 25.0), [current] * n, dt)
    t = dt * np.arange(1, n + 1)
    u1 = R1 * current * (1 - np.exp(-t / (R1 * C1)))
    u2 = R2 * current * (1 - np.exp(-t / (R2 * C2)))
    soc = soc0 - current * t / (3600 * 20.0)
    v = 3.0 + 0.4 * soc - current * R0 - u1 - u2
    assert np.max(np.abs([s.u_rc1_v for s in steps] - u1)) < 1e-9
    assert np.max(np.abs([s.u_rc2_v for s in steps] - u2)) < 1e-9
    assert np.max(np.abs([s.soc for s in steps] - soc)) < 1e-12
    assert np.max(np.abs([s.voltage_v for s in steps] - v)) < 1e-9
    # the ohmic drop appears in full at the first sample after the step
    first = model.step(model.rest_state(soc0, 25.0), current, 1e-9, T_AMB_K, hold="zoh")
    assert first.voltage_v == pytest.approx(3.0 + 0.4 * soc0 - current * R0, abs=1e-9)


def test_linear_current_ramp_matches_closed_form():
    """First-order hold: U = R k (t - tau (1 - e^{-t/tau})) for I = k t, whatever the step."""
    cell = constant_cell(r0=R0, r1=R1, r2=R2, c1=C1, c2=C2)
    model = Tecm(cell, PackLayout(1, 1))
    k = 0.05  # A/s
    for dt in (1.0, 3.0):
        t = np.arange(0.0, 900.0 + dt / 2, dt)
        steps = run_steps(model, model.rest_state(0.8, 25.0), k * t[1:], dt, hold="linear")
        for r, c, attr in ((R1, C1, "u_rc1_v"), (R2, C2, "u_rc2_v")):
            tau = r * c
            expect = r * k * (t[1:] - tau * (1 - np.exp(-t[1:] / tau)))
            assert np.max(np.abs([getattr(s, attr) for s in steps] - expect)) < 1e-9


def test_insulated_heat_integral_equals_thermal_energy():
    cell = constant_cell()
    model = Tecm(cell, PackLayout(1, 1), cooling_w_per_k=0.0)
    rng = np.random.default_rng(3)
    currents = np.clip(np.cumsum(rng.normal(0, 8, 1800)), -60, 60)
    state = model.rest_state(0.7, 25.0)._replace(current_a=currents[0])
    steps = run_steps(model, state, currents[1:], 1.0, hold="linear")
    heat_j = sum(s.heat_w * 1.0 for s in steps)
    thermal_j = cell.thermal_mass_j_per_k * (steps[-1].temp_k - state.temp_k)
    assert heat_j != 0.0
    assert thermal_j == pytest.approx(heat_j, rel=1e-6)


def _rk4_branch(u0: float, r: float, c: float, i0: float, i1: float, dt: float):
    """Independent reference: RK4 on C dU/dt = I(t) - U/R (I linear i0 -> i1) with 2e5 sub-steps,
    trapezoid on U^2/R. Returns (U at the end, energy dissipated in R)."""
    n = 200_000
    h = dt / n
    slope = (i1 - i0) / dt

    def f(t, u):
        return (i0 + slope * t) / c - u / (r * c)

    u, e, t = u0, 0.0, 0.0
    for _ in range(n):
        k1 = f(t, u)
        k2 = f(t + h / 2, u + h / 2 * k1)
        k3 = f(t + h / 2, u + h / 2 * k2)
        k4 = f(t + h, u + h * k3)
        u_new = u + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        e += h * (u * u + u_new * u_new) / (2 * r)
        u, t = u_new, t + h
    return u, e


def test_closed_form_branch_dissipation_matches_fine_integration():
    """The exact <U_k^2>/R_k per step equals a fine numerical integral of the same branch."""
    r0, r1, c1, r2, c2 = 1e-3, 1e-3, 3_000.0, 1e-3, 1e6
    cell = constant_cell(r0=r0, r1=r1, r2=r2, c1=c1, c2=c2, docv_dt_v_per_k=0.0)
    model = Tecm(cell, PackLayout(1, 1))
    state = model.rest_state(0.6, 25.0)._replace(u_rc1_v=0.02, u_rc2_v=-0.01, current_a=-10.0)
    res = model.step(state, 50.0, 2.0, T_AMB_K, hold="linear")
    u1, e1 = _rk4_branch(0.02, r1, c1, -10.0, 50.0, 2.0)
    u2, e2 = _rk4_branch(-0.01, r2, c2, -10.0, 50.0, 2.0)
    ms = ((-10.0) ** 2 + (-10.0) * 50.0 + 50.0**2) / 3
    assert res.u_rc1_v == pytest.approx(u1, abs=1e-10)
    assert res.u_rc2_v == pytest.approx(u2, abs=1e-10)
    assert res.heat_irrev_w * 2.0 == pytest.approx(r0 * ms * 2.0 + e1 + e2, rel=1e-7)


def test_cooling_relaxes_exponentially_with_time_constant_mc_over_ha():
    cell = constant_cell()
    ha = 0.8
    model = Tecm(cell, PackLayout(1, 1), cooling_w_per_k=ha)
    state = model.rest_state(0.5, 45.0)
    amb_k = 20.0 + KELVIN
    tau = cell.thermal_mass_j_per_k / ha
    steps = run_steps(model, state, [0.0] * 3000, 1.0, ambient_k=amb_k)
    t = np.arange(1, 3001)
    expect = amb_k + (state.temp_k - amb_k) * np.exp(-t / tau)
    assert np.max(np.abs([s.temp_k for s in steps] - expect)) < 1e-9


def test_reversible_heat_sign_discharge_positive_convention():
    """Discharge (I > 0) with dOCV/dT < 0: -I T dOCV/dT > 0 warms the cell; charge cools it."""
    cell = constant_cell(docv_dt_v_per_k=-2e-4)
    no_entropy = constant_cell(docv_dt_v_per_k=0.0)
    state = Tecm(cell).rest_state(0.5, 25.0)
    dis = Tecm(cell, PackLayout(1, 1)).step(state, 20.0, 1.0, T_AMB_K, hold="zoh")
    chg = Tecm(cell, PackLayout(1, 1)).step(state, -20.0, 1.0, T_AMB_K, hold="zoh")
    ref = Tecm(no_entropy, PackLayout(1, 1)).step(state, 20.0, 1.0, T_AMB_K, hold="zoh")
    assert dis.heat_rev_w == pytest.approx(20.0 * T_AMB_K * 2e-4)
    assert dis.heat_rev_w > 0 and chg.heat_rev_w < 0
    assert dis.temp_k > ref.temp_k


def test_heat_uses_mean_of_square_not_square_of_mean():
    cell = constant_cell(r0=2e-3, r1=1e-9, r2=1e-9, c1=1.0, c2=1.0, docv_dt_v_per_k=0.0)
    model = Tecm(cell, PackLayout(1, 1))
    state = model.rest_state(0.5, 25.0)._replace(current_a=-30.0)
    r = model.step(state, 30.0, 1.0, T_AMB_K, hold="linear")
    # mean current is 0, mean of I^2 over the ramp is (i0^2 + i0 i1 + i1^2)/3 = 300
    assert r.heat_irrev_w == pytest.approx(2e-3 * 300.0, rel=1e-6)
    rms = model.step(state, 30.0, 1.0, T_AMB_K, current_rms_a=25.0, hold="linear")
    assert rms.heat_irrev_w == pytest.approx(2e-3 * 625.0, rel=1e-6)


def test_out_of_range_is_flagged_not_clamped():
    cell = constant_cell(r0=0.01, capacity_ah=1.0)
    model = Tecm(cell, PackLayout(1, 1))
    state = model.rest_state(0.01, 25.0)
    r = model.step(state, 60.0, 120.0, T_AMB_K, hold="zoh")
    assert r.soc < 0  # coulomb count reported as is
    assert r.flags & Flag.SOC_OUT_OF_RANGE
    assert r.flags & Flag.VOLTAGE_BELOW_CUTOFF
    hot = model.step(model.rest_state(0.5, 80.0), 1.0, 1.0, T_AMB_K)
    assert hot.flags & Flag.TEMP_OUTSIDE_GRID
    assert math.isfinite(hot.voltage_v)


def test_pack_scaling_shares_one_temperature():
    cell = constant_cell()
    pack = Tecm(cell, PackLayout(160, 20))
    single = Tecm(cell, PackLayout(1, 1))
    state = pack.rest_state(0.8, 25.0)
    p = pack.step_pack(state, 400.0, 1.0, T_AMB_K, hold="zoh")
    c = single.step(state, 20.0, 1.0, T_AMB_K, hold="zoh")
    assert p == c
    assert pack.pack_voltage_v(p) == pytest.approx(160 * c.voltage_v)
    assert pack.pack_heat_w(p) == pytest.approx(3200 * c.heat_w)


def test_pack_layout_parse():
    assert PackLayout.parse("160S20P") == PackLayout(160, 20)
    assert str(PackLayout.parse("5s160p")) == "5S160P"
    with pytest.raises(ValueError, match="160S20P"):
        PackLayout.parse("20P160S")
