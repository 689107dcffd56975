"""The filter: sigma points, updates, chi-square consistency, guards, bad input, persistence."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cell_factory import dynamic_profile
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.estimation import Estimator, EstimatorConfig, EstimatorConfigError
from packtherm.models.estimation.guard import DivergenceGuard
from packtherm.models.estimation.unscented import SigmaPoints, ensure_spd, scalar_update
from packtherm.models.units import KELVIN

CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
PACK = PackLayout(160, 5)
NAN = math.nan


def truth_run(seconds=900, cooling=0.0, soc0=0.7, temp_c=25.0, seed=11):
    """A TECM-made drive (pack current, voltage, temperature, SOC at 1 Hz) for filter tests."""
    tecm = Tecm(CELL, PACK, cooling)
    t, i_cell = dynamic_profile(seconds, seed)
    traj = tecm.simulate(t, i_cell, tecm.rest_state(soc0, temp_c), temp_c + KELVIN)
    return tecm, t, i_cell * PACK.parallel, traj


def spd(p):
    """Symmetric positive definite, judged on the correlation matrix: P's variances span
    1e-20 to 1, so P's own smallest eigenvalue is below eigvalsh's absolute accuracy
    (eps * |P| ~ 2e-17) and can come out -4e-18 for a matrix that factors fine."""
    d = np.sqrt(np.diagonal(p))
    if not (np.allclose(p, p.T, atol=0) and np.all(d > 0)):
        return False
    return bool(np.min(np.linalg.eigvalsh(p / np.outer(d, d))) > 0)


# ---------------------------------------------------------------- building blocks


def test_sigma_points_are_filterpys():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(6, 6))
    p = a @ a.T + 0.1 * np.eye(6)
    x = rng.normal(size=6)
    sp = SigmaPoints(6, 1.0, 2.0, 0.0)
    assert np.allclose(sp.draw(x, p), sp.filterpy_points(x, p), rtol=1e-12, atol=1e-12)
    assert sp.wm.sum() == pytest.approx(1.0)


def test_scalar_update_is_the_kalman_update_and_frozen_states_stay():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(4, 4))
    p = a @ a.T + np.eye(4)
    x = rng.normal(size=4)
    h = np.array([1.0, 0.5, 0.0, -1.0])
    r = 0.3
    s = h @ p @ h + r
    k = p @ h / s
    want_x = x + k * 0.7
    want_p = p - np.outer(k, k) * s
    x1, p1 = x.copy(), p.copy()
    scalar_update(x1, p1, p @ h, s, 0.7)
    assert np.allclose(x1, want_x) and np.allclose(p1, want_p)
    frozen = np.array([False, True, False, True])
    x2, p2 = x.copy(), p.copy()
    scalar_update(x2, p2, p @ h, s, 0.7, frozen)
    assert x2[1] == x[1] and x2[3] == x[3]
    kf = np.where(frozen, 0.0, k)
    i_kh = np.eye(4) - np.outer(kf, h)
    joseph = i_kh @ p @ i_kh.T + r * np.outer(kf, kf)
    assert np.allclose(p2, joseph)
    assert spd(0.5 * (p2 + p2.T))
    assert np.trace(p1) < np.trace(p2) < np.trace(p)  # the frozen update learns less


def test_ensure_spd_repairs_an_indefinite_matrix():
    p = np.array([[1.0, 2.0], [2.0, 1.0]])  # eigenvalues 3 and -1
    assert ensure_spd(p, np.array([1e-6, 1e-6]))
    assert spd(p)


def test_divergence_guard_chi_square_window():
    g = DivergenceGuard(window_ticks=10, p=1e-6, divergence_ticks=3)
    rng = np.random.default_rng(0)
    assert not any(g.add(float(rng.chisquare(1)), 1) for _ in range(2000))
    fired = [g.add(50.0, 1) for _ in range(10)]
    assert fired.index(True) <= 5


def test_divergence_guard_says_when_the_voltage_alone_explains_it():
    rng = np.random.default_rng(3)
    g = DivergenceGuard(window_ticks=30, p=1e-6, divergence_ticks=3)
    for _ in range(40):  # the voltage far out, temperature and SOC chi-square
        v, rest = 9.0 * float(rng.chisquare(1)), float(rng.chisquare(2))
        fired = g.add(v + rest, 3, v)
    assert fired and g.voltage_explains()
    g.clear()
    for _ in range(40):  # the BMS SOC far out: the voltage does not explain it
        v, soc = float(rng.chisquare(1)), 30.0
        fired = g.add(v + soc, 2, v)
    assert fired and not g.voltage_explains()
    g.clear()
    for _ in range(40):  # no voltage update at all (a stale voltage)
        fired = g.add(30.0, 1)
    assert fired and not g.voltage_explains()
    g.clear()
    for _ in range(40):  # the voltage the only measurement: nothing vouches for the rest
        fired = g.add(30.0, 1, 30.0)
    assert fired and not g.voltage_explains()


def test_a_voltage_model_error_widens_the_voltage_bias_and_keeps_the_state():
    """A polarisation the cell file lacks, building to 30 mV per cell over 100 s (a long
    charge's, on a slow-kinetics cell): the voltage alone leaves its band, so the filter
    lets its voltage bias take the error instead of restarting, and the temperature, SOC
    and resistance factor stay where they were."""
    tecm, t, current, traj = truth_run(700)
    volt = traj.voltage_v * PACK.series
    extra_v = np.clip((t - 300.0) / 100.0, 0.0, 1.0) * 0.03 * (t < 500.0)
    reading = np.round(traj.temp_k - KELVIN)
    est = Estimator(tecm, EstimatorConfig())
    out = run(est, t, current, volt - extra_v * PACK.series, reading, 100 * traj.soc,
              np.full(len(t), 25.0))  # fmt: skip
    assert est.counters["voltage_widenings"] >= 1
    assert est.counters["resets"] == 0
    assert max(abs(e.r_scale - 1.0) for e in out[250:]) < 0.05
    assert max(abs(e.temp_c - (tk - KELVIN)) for e, tk in zip(out, traj.temp_k, strict=True)) < 0.05


def test_with_the_bms_soc_stale_a_voltage_divergence_still_restarts():
    """The BMS SOC has gone stale, so nothing vouches for the SOC: a wrong SOC the filter is
    sure of shows in the voltage alone, and the restart (not a widened voltage bias) is
    what puts it right."""
    tecm, _t, current, traj = truth_run(500)
    est = Estimator(tecm, EstimatorConfig())
    volt = traj.voltage_v * 160
    for k in range(500):
        if k == 260:  # the BMS silent since tick 200, stale since 230
            est.set_soc(est.estimate.soc + 0.3, 0.005)
        bms = 100 * traj.soc[k] if k < 200 else NAN
        est.step(1.0, current[k], NAN, volt[k], 25.0, bms, 25.0)
    assert est.counters["resets"] >= 1 and est.counters["voltage_widenings"] == 0


def test_config_errors_name_the_field():
    with pytest.raises(EstimatorConfigError, match=r"^sensor_step_k must be >= 0"):
        EstimatorConfig(sensor_step_k=-1.0)
    with pytest.raises(EstimatorConfigError, match=r"^voltage_noise_v must be a finite number"):
        EstimatorConfig(voltage_noise_v=float("nan"))
    with pytest.raises(EstimatorConfigError, match=r"^use_voltage must be true or false"):
        EstimatorConfig(use_voltage="yes")
    with pytest.raises(EstimatorConfigError, match=r"^unknown estimator setting"):
        EstimatorConfig().replace(sensor_stepp_k=1.0)
    with pytest.raises(EstimatorConfigError, match=r"^band_update must be"):
        EstimatorConfig(band_update="gauss")
    with pytest.raises(EstimatorConfigError, match=r"^nis_window_ticks must be an integer"):
        EstimatorConfig(nis_window_ticks=0)


# ---------------------------------------------------------------- the filter on TECM data


def run(est, t, current, volt, reading, soc_pct, amb):
    out = []
    for k in range(len(t)):
        dt = t[k] - t[k - 1] if k else 1.0
        out.append(est.step(dt, current[k], NAN, volt[k], reading[k], soc_pct[k], amb[k]))
    return out


def test_consistent_on_its_own_model_normalised_innovations_are_chi_square():
    """Truth from the same TECM, white measurement noise as configured: the NIS of every
    measurement averages 1 (chi-square with one degree of freedom per measurement)."""
    tecm, t, current, traj = truth_run(1500, cooling=0.5)
    rng = np.random.default_rng(1)
    cfg = EstimatorConfig(
        sensor_step_k=0.0, sensor_noise_k=0.05, voltage_noise_v=0.002, soc_bms_noise=0.01,
        voltage_bias_sigma_v=1e-6, q_voltage_bias_v=0.0, q_temp_k=1e-6, q_temp_rel=0.0,
        q_soc=1e-7, q_soc_rel=0.0,
    )  # fmt: skip
    volt = (traj.voltage_v + rng.normal(0, 0.002, len(t))) * PACK.series
    reading = traj.temp_k - KELVIN + rng.normal(0, 0.05, len(t))
    soc_pct = 100 * (traj.soc + rng.normal(0, 0.01, len(t)))
    est = Estimator(tecm, cfg)
    innov = {"voltage_v": [], "temp_k": [], "soc": []}
    nis, dof = [], []
    for k in range(len(t)):
        e = est.step(1.0, current[k], NAN, volt[k], reading[k], soc_pct[k], 25.0)
        if k > 100:
            nis.append(e.nis)
            dof.append(sum(not math.isnan(v) for v in e.innovations.values()))
            for name, v in e.innovations.items():
                innov[name].append(v)
    assert sum(dof) == 3 * (len(t) - 101)
    # unbiased innovations whose spread is what the filter predicts: the summed NIS is
    # chi-square with sum(dof) degrees of freedom, mean 1 per degree (sd 0.02 here)
    assert abs(np.mean(innov["temp_k"])) < 0.01
    assert abs(np.mean(innov["soc"])) < 0.002
    assert abs(np.mean(innov["voltage_v"])) < 2e-4
    assert sum(nis) / sum(dof) == pytest.approx(1.0, abs=0.06)
    assert est.counters["resets"] == 0
    assert spd(est.P)


def test_without_measurements_the_estimate_is_the_open_loop_despite_uncertain_factors():
    """The estimate runs on its most probable state, not on the sigma points' average: with
    nothing to learn from, wide priors on the resistance, cooling and capacity factors leave
    it on the cell file's TECM (the sigma points' mean ended 60 mK away from it here)."""
    tecm, _t, current, _traj = truth_run(1500, cooling=2.0)
    cfg = EstimatorConfig(use_voltage=False, use_temp_sensor=False, use_soc_bms=False)
    est = Estimator(tecm, cfg)
    first = est.step(1.0, 0.0, NAN, NAN, NAN, 70.0, 25.0)  # soaked, SOC from the BMS
    assert first.initialised and first.cooling_scale == 1.0
    state = tecm.rest_state(0.7, 25.0)
    worst_k = worst_soc = 0.0
    for i_pack in current:
        e = est.step(1.0, i_pack, NAN, NAN, NAN, NAN, 25.0)
        state = tecm.step(state, i_pack / PACK.parallel, 1.0, 25.0 + KELVIN).state
        worst_k = max(worst_k, abs(e.temp_c + KELVIN - state.temp_k))
        worst_soc = max(worst_soc, abs(e.soc - state.soc))
    assert worst_k < 1e-9 and worst_soc < 1e-12
    assert state.temp_k - (25.0 + KELVIN) > 0.5  # a drive that heats, so it could fail
    assert e.temp_sigma_k > 0.05 and e.cooling_scale_sigma > 0.3  # and the filter is unsure


def test_learns_resistance_factor_of_a_mis_set_cell_from_voltage():
    from packtherm.models.estimation import perturb_cell

    _tecm, t, current, traj = truth_run(900)
    volt = traj.voltage_v * PACK.series
    reading = np.round(traj.temp_k - KELVIN)
    est = Estimator(Tecm(perturb_cell(CELL, r=1.3), PACK), EstimatorConfig())
    out = run(est, t, current, volt, reading, 100 * traj.soc, np.full(len(t), 25.0))
    assert out[-1].r_scale == pytest.approx(1 / 1.3, rel=0.01)
    assert max(abs(e.temp_c - (tk - KELVIN)) for e, tk in zip(out, traj.temp_k, strict=True)) < 0.05


def test_quantised_sensor_edge_update_puts_the_estimate_on_the_edge():
    """A reading that changes from 25 to 26 says the truth has just crossed 25.5."""
    tecm = Tecm(CELL, PACK)
    est = Estimator(tecm, EstimatorConfig(soak_sigma_k=0.3))
    est.step(1.0, 0.0, NAN, 3.3 * 160, 25.0, 60.0, 25.0)
    for _ in range(5):
        e = est.step(1.0, 0.0, NAN, NAN, 25.0, 60.0, 25.0)
    assert e.temp_c == pytest.approx(25.0, abs=0.01)  # inside the band: nothing moves it
    e = est.step(1.0, 0.0, NAN, NAN, 26.0, 60.0, 25.0)
    assert e.temp_c == pytest.approx(25.5, abs=0.01)
    assert e.temp_sigma_k < 0.05
    assert est.counters["edge_updates"] == 1


@pytest.mark.parametrize(("ambient", "reading", "temp0"), [(25.3, 25.0, 25.3), (31.0, 25.0, 25.0)])
def test_start_soaked_pack_at_ambient_else_at_the_band_centre(ambient, reading, temp0):
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig())
    e = est.step(1.0, 0.0, NAN, 3.3 * 160, reading, 60.0, ambient)
    assert e.initialised and e.temp_c == pytest.approx(temp0, abs=1e-9)
    band = 1 / 12 + EstimatorConfig().sensor_noise_k ** 2
    soak = EstimatorConfig().soak_sigma_k
    assert e.temp_sigma_k == pytest.approx(soak if ambient == 25.3 else math.sqrt(band))


def test_start_soc_from_ocv_at_rest_without_a_bms():
    soc0 = 0.25  # on the OCV's steep part
    v = CELL.ocv_at(soc0, 25.0) * 160
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig(use_soc_bms=False))
    e = est.step(1.0, 0.0, NAN, v, 25.0, NAN, 25.0)
    assert e.soc == pytest.approx(soc0, abs=0.01)
    assert e.soc_sigma < 0.1


def test_bms_soc_corrects_a_wrong_start_quickly():
    tecm, _t, current, traj = truth_run(120)
    est = Estimator(tecm, EstimatorConfig())
    k = 0
    e = est.step(1.0, current[0], NAN, traj.voltage_v[0] * 160, 25.0, 100 * traj.soc[0], 25.0)
    est.set_soc(e.soc + 0.1, 0.1)
    for k in range(1, 30):
        e = est.step(1.0, current[k], NAN, traj.voltage_v[k] * 160, 25.0, 100 * traj.soc[k], 25.0)
    assert abs(e.soc - traj.soc[k]) < 0.01


# ---------------------------------------------------------------- bad and missing input


def test_nan_measurements_are_skipped_counted_and_aged():
    tecm, _t, current, traj = truth_run(60)
    est = Estimator(tecm, EstimatorConfig())
    est.step(1.0, current[0], NAN, traj.voltage_v[0] * 160, 25.0, 70.0, 25.0)
    for k in range(1, 11):
        e = est.step(1.0, current[k], NAN, NAN, NAN, NAN, NAN)
    assert e.ages_s["voltage_v"] == 10.0 and e.ages_s["temp_sensor_c"] == 10.0
    assert e.ages_s["current_a"] == 0.0
    assert est.counters["voltage_v_missing"] == 10 and est.counters["ambient_c_missing"] == 10
    assert all(math.isnan(v) for v in e.innovations.values())
    assert math.isfinite(e.temp_c) and math.isfinite(e.soc)


def test_missing_current_is_held_then_taken_as_zero():
    tecm = Tecm(CELL, PACK)
    cfg = EstimatorConfig(current_hold_s=3.0, use_soc_bms=False, learn_capacity=False)
    est = Estimator(tecm, cfg)
    est.step(1.0, 100.0, NAN, 3.3 * 160, 25.0, 70.0, 25.0)
    soc = [est.step(1.0, NAN, NAN, 3.3 * 160, 25.0, NAN, 25.0).soc for _ in range(6)]
    per_tick = 100.0 / 5 / (3600 * CELL.capacity_ah)
    drops = -np.diff(soc)
    assert drops[0] == pytest.approx(per_tick, rel=1e-6)  # held
    assert drops[-1] == pytest.approx(0.0, abs=1e-12)  # past the hold: no current
    assert est.counters["current_a_missing"] == 6


@pytest.mark.parametrize("bad_dt", [0.0, -1.0, NAN, math.inf, "x", None])
def test_bad_dt_skips_the_tick_and_never_raises(bad_dt):
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig())
    e0 = est.step(1.0, 0.0, NAN, 3.3 * 160, 25.0, 70.0, 25.0)
    e1 = est.step(bad_dt, 50.0, NAN, 3.3 * 160, 25.0, 70.0, 25.0)
    assert e1 is e0 and est.counters["skipped_ticks"] == 1


def test_garbage_values_never_raise():
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig())
    for args in ((None, "a", [], {}, object(), 25.0), (1e308, -1e308, 1e300, -1e300, 1e9, 1e9)):
        e = est.step(1.0, *args)
        assert isinstance(e.initialised, bool)
    assert 0.0 <= est.x[0] <= 1.0


def test_divergence_forced_and_recovered():
    """A start the filter is far too sure of (SOC 30 % off with a 0.5 % sigma): the BMS SOC's
    NIS leaves its chi-square band, the estimator re-initialises from the measurements,
    counts it, and follows the truth again; what it had learned is kept."""
    tecm, _t, current, traj = truth_run(400)
    est = Estimator(tecm, EstimatorConfig())
    volt = traj.voltage_v * 160
    for k in range(200):
        est.step(1.0, current[k], NAN, volt[k], 25.0, 100 * traj.soc[k], 25.0)
    r_before = est.estimate.r_scale
    assert est.counters["resets"] == 0
    est.set_soc(est.estimate.soc + 0.3, 0.005)
    resets_at = None
    for k in range(200, 400):
        e = est.step(1.0, current[k], NAN, volt[k], 25.0, 100 * traj.soc[k], 25.0)
        if resets_at is None and e.resets:
            resets_at = k
    assert est.counters["resets"] == 1 and e.resets == 1
    assert resets_at - 200 <= EstimatorConfig().divergence_ticks + 5
    assert e.soc == pytest.approx(traj.soc[-1], abs=0.01)
    assert e.r_scale == pytest.approx(r_before, rel=0.05)


def test_soc_is_kept_in_range_and_impossible_values_are_no_measurement():
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig())
    for _ in range(30):
        e = est.step(1.0, 0.0, NAN, 3.45 * 160, 25.0, 109.0, 25.0)
        assert 0.0 <= e.soc <= 1.0
    assert e.soc > 0.97
    for _ in range(30):
        e = est.step(1.0, 0.0, NAN, 2.9 * 160, 25.0, -9.0, 25.0)
        assert 0.0 <= e.soc <= 1.0
    assert e.soc < 0.1
    n = est.counters["implausible"]
    e = est.step(1.0, 1e6, NAN, 1e6, 900.0, 250.0, -300.0)  # all impossible
    assert est.counters["implausible"] == n + 5
    assert all(math.isnan(v) for v in e.innovations.values())


# ---------------------------------------------------------------- persistence


def test_to_dict_from_dict_round_trip_resumes_exactly():
    tecm, _t, current, traj = truth_run(300, cooling=0.5)
    cfg = EstimatorConfig(sensor_lag_s=15.0, sensor_offset_sigma_k=0.3)
    a = Estimator(tecm, cfg)
    volt = traj.voltage_v * 160
    reading = np.round(traj.temp_k - KELVIN)
    for k in range(150):
        a.step(1.0, current[k], NAN, volt[k], reading[k], 100 * traj.soc[k], 25.0)
    a.step(1.0, current[150], NAN, NAN, NAN, NAN, NAN)  # ages and a held current in the state
    state = json.loads(json.dumps(a.to_dict()))  # plain JSON
    b = Estimator.from_dict(state, tecm)
    assert b.to_dict() == a.to_dict()
    for k in range(151, 300):
        ea = a.step(1.0, current[k], NAN, volt[k], reading[k], 100 * traj.soc[k], 25.0)
        eb = b.step(1.0, current[k], NAN, volt[k], reading[k], 100 * traj.soc[k], 25.0)
        assert ea == eb
    with pytest.raises(ValueError, match="states"):
        Estimator.from_dict(state, Tecm(CELL, PACK, 0.0))  # no cooling: another layout


# ---------------------------------------------------------------- fuzz


value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-500, 500),
    st.just(NAN),
)


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@example(  # found by a random run: a soaked start with a lagging sensor and no reading yet
    # set the cell and the sensor state to one value correlated exactly 1, P singular
    ticks=[(0.0, NAN, 451.044561725487, NAN, 51.50104012588325, NAN),
           (1.0, 0.0, NAN, NAN, 59.701827356744985, 0.0)],
    lag=20.0,
    cooling=0.0,
)  # fmt: skip
@example(  # found by a random run: U_RC1's variance 2e-18 next to 0.09, P's eigvalsh -4e-18
    ticks=[(1.0, NAN, 440.0, NAN, 0.0, 0.0), (1.0, 0.0, NAN, 13.75, 0.0, 0.0),
           (3.21875, NAN, 440.0, NAN, 0.0, 0.0), (0.0, NAN, NAN, 10.0, 0.0, 0.0),
           (2.0, NAN, 440.0, 39.0, 0.0, 0.0), (3.0, 0.0, 440.0, 10.0, NAN, NAN),
           (4.0, NAN, 440.0, NAN, NAN, NAN)],
    lag=0.0,
    cooling=0.0,
)  # fmt: skip
@given(
    ticks=st.lists(
        st.tuples(
            st.one_of(st.floats(0.1, 5.0), st.just(0.0), st.just(NAN)),
            st.one_of(st.floats(-600, 600), st.just(NAN)),
            st.one_of(st.floats(440, 590), st.floats(0, 1000), st.just(NAN)),
            st.one_of(st.floats(10, 45), st.integers(10, 45).map(float), st.just(NAN)),
            st.one_of(st.floats(-5, 105), st.just(NAN)),
            st.one_of(st.floats(0, 45), st.just(NAN)),
        ),
        min_size=1,
        max_size=60,
    ),
    lag=st.sampled_from([0.0, 20.0]),
    cooling=st.sampled_from([0.0, 1.0]),
)
def test_fuzz_p_stays_spd_and_states_in_range(ticks, lag, cooling):
    est = Estimator(Tecm(CELL, PACK, cooling), EstimatorConfig(sensor_lag_s=lag))
    lo, hi = math.log(0.3), math.log(3.0)
    for dt, cur, volt, reading, soc, amb in ticks:
        e = est.step(dt, cur, abs(cur) if cur == cur else NAN, volt, reading, soc, amb)
        if est.initialised:
            assert spd(est.P)
            assert 0.0 <= est.x[0] <= 1.0
            i = est.layout.index("ln_r_scale")
            assert lo - 1e-12 <= est.x[i] <= hi + 1e-12
            assert math.isfinite(e.temp_c) and math.isfinite(e.soc) and e.temp_sigma_k > 0


def test_repair_works_across_variances_of_very_different_size():
    """Variances from 1e-20 (a vanishing RC branch) to 1 (a factor's logarithm): a nearly
    singular correlation is repaired on the correlation matrix, and sigma points drawn."""
    d = np.array([1e-10, 1e-5, 0.1, 1.0])
    c = np.array([[1, 0.999999, 0, 0], [0.999999, 1, 0, 0], [0, 0, 1, -1.0], [0, 0, -1.0, 1]])
    p = c * np.outer(d, d)
    floor = np.full(4, 1e-24)
    assert ensure_spd(p, floor)
    assert np.allclose(np.sqrt(np.diagonal(p)), d, rtol=1e-6)
    pts = SigmaPoints(4, 1.0, 2.0, 0.0).draw(np.zeros(4), p)
    assert np.all(np.isfinite(pts))
