"""The sensor model: lag, quantisation, what a band says; the simulated CAN signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm, truncnorm

from packtherm.models.estimation import simulate_bms_soc, simulate_temp_sensor
from packtherm.models.estimation.sensor import (
    _std_band_moments,
    band_site,
    first_order_lag,
    lag_step,
    quantise,
)


def test_lag_of_a_step_and_of_a_ramp_match_the_closed_forms():
    tau = 20.0
    # constant cell temperature: exponential approach
    ts = 0.0
    for _ in range(30):
        ts = lag_step(ts, 1.0, 1.0, 1.0, tau)
    assert ts == pytest.approx(1.0 - math.exp(-30.0 / tau), rel=1e-12)
    # ramp T = k t from rest: T_s = k (t - tau (1 - e^{-t/tau})), whatever the step
    k = 0.01
    for dt in (1.0, 7.0):
        t = np.arange(0.0, 301.0, dt)
        got = first_order_lag(t, k * t, tau)
        want = k * (t - tau * (1.0 - np.exp(-t / tau)))
        assert np.max(np.abs(got - want)) < 1e-12
    assert lag_step(3.0, 1.0, 2.0, 1.0, 0.0) == 2.0  # no lag: the cell's own


def test_quantise_rounds_halves_up_and_zero_step_is_identity():
    assert quantise(np.array([24.49, 24.5, 25.49, -0.5]), 1.0).tolist() == [24.0, 25.0, 25.0, 0.0]
    assert quantise(np.array([25.12, 25.13]), 0.25).tolist() == [25.0, 25.25]
    x = np.array([1.234])
    assert quantise(x, 0.0) is x


@pytest.mark.parametrize(("a", "b"), [(-1, 1), (0.5, 2), (-3, -2.5), (5, 6), (-0.2, 50), (-7, 7)])
def test_band_moments_match_scipy_truncnorm(a, b):
    m, v, logp = _std_band_moments(a, b)
    t = truncnorm(a, b)
    assert m == pytest.approx(t.mean(), abs=1e-9)
    assert v == pytest.approx(t.var(), rel=1e-6, abs=1e-12)
    assert logp == pytest.approx(math.log(norm.cdf(b) - norm.cdf(a)), rel=1e-6)


@pytest.mark.parametrize(("a", "b"), [(30, 31), (40, 1e9), (-1e9, -45), (300, 301)])
def test_band_far_in_the_tail_is_the_near_edge_not_nan(a, b):
    m, v, logp = _std_band_moments(a, b)
    near = a if abs(a) < abs(b) else b
    assert abs(m - near) == pytest.approx(1 / abs(near), rel=0.02)  # exponential tail
    assert v == pytest.approx(1 / near**2, rel=0.05)
    assert math.isfinite(logp)


@pytest.mark.parametrize("a", [-3.0, 0.0, 2.0, 40.0])
def test_a_thin_band_is_uniform_across(a):
    w = 1e-4
    m, v, logp = _std_band_moments(a, a + w)
    assert m == pytest.approx(a + w / 2, abs=w * 1e-3)
    assert v == pytest.approx(w * w / 12, rel=1e-3)
    log_pdf = -0.5 * (a + w / 2) ** 2 - 0.5 * math.log(2 * math.pi)
    assert logp == pytest.approx(log_pdf + math.log(w), rel=1e-3)


def test_band_site_inside_outside_and_at_the_edge():
    # deep inside a 1 K band with 0.02 K noise: a reading that agrees says nothing
    g, h = band_site(25.0, 24.5, 25.5, 0.02)
    assert abs(g) < 1e-12 and h < 1e-12
    # far outside: a measurement at the edge of variance sd^2 (z = m + g/H)
    g, h = band_site(26.0, 24.5, 25.5, 0.05)
    assert h == pytest.approx(1 / 0.05**2, rel=0.01)
    assert 26.0 + g / h == pytest.approx(25.5, abs=0.02)
    # at the edge: half the prior's mass is ruled out, so it pulls inwards
    g, h = band_site(25.5, 24.5, 25.5, 0.1)
    assert g < 0 and h > 0


@settings(max_examples=80)
@given(mean=st.floats(20.0, 30.0), sd=st.floats(0.01, 1.0))
def test_band_site_is_the_gradient_and_curvature_of_the_log_likelihood(mean, sd):
    def log_l(h):
        a, b = (24.5 - h) / sd, (25.5 - h) / sd
        p = norm.sf(a) - norm.sf(b) if a > 0 else norm.cdf(b) - norm.cdf(a)  # no cancellation
        return math.log(p + 1e-300)

    g, h = band_site(mean, 24.5, 25.5, sd)
    e = 1e-3 * sd
    if log_l(mean) > -200:  # finite differences only where the likelihood is representable
        assert g == pytest.approx((log_l(mean + e) - log_l(mean - e)) / (2 * e), rel=1e-3, abs=1e-3)
        d2 = (log_l(mean + e) - 2 * log_l(mean) + log_l(mean - e)) / (e * e)
        assert h == pytest.approx(-d2, rel=2e-2, abs=1e-2 / sd**2)
    assert h >= 0.0


def test_simulated_sensor_is_lagged_offset_quantised_with_dropouts():
    t = np.arange(0.0, 601.0)
    truth = 25.0 + 0.005 * t
    r = simulate_temp_sensor(t, truth, 1.0, 0.0, 20.0, 0.3, ((100.0, 159.0),))
    valid = ~np.isnan(r)
    assert np.all(np.isnan(r[100:160])) and valid.sum() == len(t) - 60
    assert np.all(r[valid] == np.round(r[valid]))
    # the first crossing of 25.5 happens when the lagged truth + 0.3 reaches it
    lagged = first_order_lag(t, truth, 20.0) + 0.3
    k = int(np.argmax(r == 26.0))
    assert lagged[k] >= 25.5 > lagged[k - 1]


def test_simulated_bms_soc_wanders_slowly_and_is_quantised():
    t = np.arange(0.0, 20001.0)
    soc = np.full(len(t), 60.0)
    b = simulate_bms_soc(t, soc, error_sigma_pct=0.5, error_tau_s=600.0, resolution_pct=0.5)
    assert np.all(np.abs(b / 0.5 - np.round(b / 0.5)) < 1e-9)
    err = b - soc
    assert 0.3 < np.std(err) < 0.75  # stationary sigma 0.5 plus the resolution
    lag1 = np.corrcoef(err[:-1], err[1:])[0, 1]
    assert lag1 > 0.9  # a slowly wandering error, not white noise
