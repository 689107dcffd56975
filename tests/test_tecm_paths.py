"""The scalar step and the vectorised simulation solve the same equations; property tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cell_factory import constant_cell
from hypothesis import given, settings
from hypothesis import strategies as st

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN

DEFAULT_CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
# the literature set, smooth with the paper's trends (tools/make_lfp_20ah.py)
REPRESENTATIVE = load_cell_parameters(bundled("cells/lfp-20ah-representative.yaml"))


def step_loop(model, t, i, state, ambient_k, hold="linear"):
    state = state._replace(current_a=i[0])
    out = []
    for k in range(1, len(t)):
        r = model.step(state, i[k], t[k] - t[k - 1], ambient_k, hold=hold)
        out.append(r)
        state = r.state
    return out


@pytest.mark.parametrize("cooling", [0.0, 0.6])
@pytest.mark.parametrize("hold", ["linear", "zoh"])
@pytest.mark.parametrize("cell", [DEFAULT_CELL, constant_cell()], ids=["bv-default", "table"])
def test_step_and_simulate_agree(cell, hold, cooling):
    model = Tecm(cell, PackLayout(1, 1), cooling_w_per_k=cooling)
    rng = np.random.default_rng(7)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, 1500)]))
    i = np.clip(np.cumsum(rng.normal(0, 6, len(t))), -60, 60)
    state = model.rest_state(0.6, 30.0)
    steps = step_loop(model, t, i, state, 24.0 + KELVIN, hold)
    traj = model.simulate(t, i, state, 24.0 + KELVIN, hold=hold)
    for field in ("voltage_v", "temp_k", "soc", "u_rc1_v", "u_rc2_v", "heat_w"):
        got = getattr(traj, field)[1:]
        want = np.array([getattr(s, field) for s in steps])
        assert np.max(np.abs(got - want)) < 1e-9, field
    assert np.array_equal(traj.flags[1:], [s.flags for s in steps])


def test_ohmic_drop_uses_r0_at_the_end_current_heat_uses_the_rms():
    """A current reversing within a step: RMS 34.6 A, end current 60 A, R0 falls with current."""
    model = Tecm(DEFAULT_CELL, PackLayout(1, 1))
    state = model.rest_state(0.5, 25.0)._replace(current_a=-60.0)
    r = model.step(state, 60.0, 1.0, 298.15, hold="linear")
    rms = math.sqrt((60.0**2 - 60.0**2 + 60.0**2) / 3.0)
    r0_rms = DEFAULT_CELL.rc_at(0.5, 25.0, rms)[0][0]
    r0_end = DEFAULT_CELL.rc_at(0.5, 25.0, 60.0)[0][0]
    assert r0_end < r0_rms
    expect = DEFAULT_CELL.ocv_at(r.soc, r.temp_k - KELVIN) - 60.0 * r0_end - r.u_rc1_v - r.u_rc2_v
    assert r.voltage_v == pytest.approx(expect, abs=1e-12)
    assert r.heat_irrev_w > r0_rms * rms**2  # R0 part at the RMS, plus the branches


def test_default_cell_trends_follow_the_paper():
    """Resistances rise as temperature and SOC fall, and fall as current rises (section 2.1)."""
    c = REPRESENTATIVE
    for k in range(3):  # R0, R1, R2
        cold = c.rc_at(0.5, 15.0, 20.0)[0][k]
        warm = c.rc_at(0.5, 45.0, 20.0)[0][k]
        low_soc = c.rc_at(0.1, 25.0, 20.0)[0][k]
        mid_soc = c.rc_at(0.6, 25.0, 20.0)[0][k]
        small_i = c.rc_at(0.5, 25.0, 10.0)[0][k]
        large_i = c.rc_at(0.5, 25.0, 60.0)[0][k]
        beyond = c.rc_at(0.5, 25.0, 120.0)[0][k]
        assert cold > warm and low_soc > mid_soc and small_i > large_i > beyond > 0


def test_outside_grid_is_clamped_and_flagged_never_nan():
    c = DEFAULT_CELL
    values, flags = c.rc_at(-0.2, 70.0, 500.0)
    assert all(math.isfinite(v) and v > 0 for v in values)
    assert flags  # SOC and temperature left the grid
    assert math.isfinite(c.ocv_at(1.3, -30.0))
    many, fl = c.rc_at_many(np.array([0.5, -0.2]), np.array([25.0, 70.0]), np.array([20.0, 500.0]))
    assert np.allclose(many[1], values) and fl[0] == 0 and fl[1] == flags


@pytest.mark.parametrize("cooling", [1.1125369292536007e-308, 1e-12, 0.0])
def test_vanishing_cooling_is_insulated_not_nan(cooling):
    """Found by hypothesis: hA near zero once divided by itself; now the limit hA -> 0 holds."""
    model = Tecm(DEFAULT_CELL, PackLayout(1, 1), cooling_w_per_k=cooling)
    insulated = Tecm(DEFAULT_CELL, PackLayout(1, 1))
    t, i = np.array([0.0, 1.0]), np.array([0.0, 36.0])
    got = model.simulate(t, i, model.rest_state(1.0, 0.0), 273.15)
    want = insulated.simulate(t, i, model.rest_state(1.0, 0.0), 273.15)
    assert np.all(np.isfinite(got.voltage_v))
    assert got.temp_k[-1] == pytest.approx(want.temp_k[-1], abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    currents=st.lists(st.floats(-60.0, 60.0), min_size=2, max_size=200),
    soc0=st.floats(0.05, 1.0),
    temp_c=st.floats(-10.0, 60.0),
    cooling=st.floats(0.0, 5.0),
)
def test_any_profile_within_3c_gives_finite_outputs(currents, soc0, temp_c, cooling):
    model = Tecm(DEFAULT_CELL, PackLayout(1, 1), cooling_w_per_k=cooling)
    t = np.arange(len(currents), dtype=float)
    traj = model.simulate(t, np.array(currents), model.rest_state(soc0, temp_c), temp_c + KELVIN)
    for field in ("voltage_v", "temp_k", "soc", "heat_w"):
        assert np.all(np.isfinite(getattr(traj, field))), field


@settings(max_examples=40, deadline=None)
@given(
    magnitudes=st.lists(st.floats(0.0, 60.0), min_size=2, max_size=200),
    sign=st.sampled_from([1.0, -1.0]),
    soc0=st.floats(0.1, 0.9),
)
def test_soc_is_monotone_under_constant_sign_current(magnitudes, sign, soc0):
    model = Tecm(DEFAULT_CELL, PackLayout(1, 1))
    state = model.rest_state(soc0, 25.0)._replace(current_a=sign * magnitudes[0])
    socs = [soc0]
    for m in magnitudes[1:]:
        r = model.step(state, sign * m, 1.0, 298.15)
        state = r.state
        socs.append(r.soc)
    d = np.diff(socs)
    assert np.all(d <= 0) if sign > 0 else np.all(d >= 0)


def test_an_unknown_hold_is_rejected_not_read_as_zero_order():
    model = Tecm(load_cell_parameters(bundled("cells/lfp-20ah.yaml")))
    state = model.rest_state(0.5, 25.0)
    with pytest.raises(ValueError, match="hold must be one of linear, zoh, got 'ZOH'"):
        model.step(state, 20.0, 1.0, 298.15, hold="ZOH")  # type: ignore[arg-type]
    t = np.arange(3.0)
    with pytest.raises(ValueError, match="hold"):
        model.simulate(t, np.full(3, 20.0), state, 298.15, hold="step")  # type: ignore[arg-type]
