"""Identification on other labs' HPPC protocols: named variants, protocol detection, logs
faster than 1 Hz, and the SOC-step pseudo-OCV's tie to the rested points."""

from __future__ import annotations

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.identification.identify import identify_cell
from packtherm.models.identification.level_types import LevelFit
from packtherm.models.identification.ocv import (
    SOC_LAG_25C_S,
    TIE_DECAY_S,
    pseudo_ocv,
    soc_lag_s,
    surface_soc,
)
from packtherm.models.identification.ocv_curve import (
    DEFAULT_OCV_METHOD,
    OCV_METHODS,
    SOC_STEP_METHODS,
)
from packtherm.models.identification.segments import Run, segment_runs
from packtherm.models.identification.thinning import sample_period_s, thin_for_fit
from packtherm.models.protocols.hppc import HppcProtocol
from packtherm.models.protocols.hppc_log import HppcLog
from packtherm.models.protocols.hppc_variants import VARIANTS, variant
from packtherm.models.protocols.schedule import sample_schedule
from packtherm.models.protocols.synth import synthesize_hppc

THERMOSTAT_W_PER_K = 1e4
# a short log of the USABC-like kind: from the rested full cell, 1C/3C pulses with regen
# pulses at 75 %, steps at C/3, logged at 10 Hz
SHORT_10HZ = HppcProtocol(
    c_rates=(1.0, 3.0),
    charge_rate_fraction=0.75,
    soc_levels=(1.0, 0.9, 0.8, 0.7),
    soc_step_c_rate=1.0 / 3.0,
    top_charge_soc=0.0,
    initial_rest_s=1800.0,
    relax_s=1800.0,
    sample_s=0.1,
)


@pytest.fixture(scope="module")
def cell():
    return load_cell_parameters(bundled("cells/lfp-20ah.yaml"))


def test_every_variant_builds_a_schedule_and_an_unknown_name_lists_the_known_ones():
    assert "packtherm" in VARIANTS and sum(v.held_out for v in VARIANTS.values()) == 1
    for v in VARIANTS.values():
        t, i, _ = sample_schedule(v.protocol.segments(20.0), v.protocol.sample_s)
        assert np.all(np.diff(t) > 0) and v.chamber_w_per_k > 0
        assert sample_period_s(t) == pytest.approx(v.protocol.sample_s, rel=1e-6)
        assert np.max(np.abs(i)) == pytest.approx(max(v.protocol.c_rates) * 20.0)
    with pytest.raises(ValueError, match="known: packtherm"):
        variant("nonesuch")


def _log(cell, protocol: HppcProtocol, name: str) -> HppcLog:
    return HppcLog.from_table(name, synthesize_hppc(cell, 25.0, protocol, THERMOSTAT_W_PER_K))


def test_a_fast_log_is_thinned_to_one_sample_a_second_keeping_every_current_edge(cell):
    log = _log(cell, SHORT_10HZ, "fast.csv")
    assert sample_period_s(log.time_s) == pytest.approx(0.1)
    thinned, rows = thin_for_fit(log, pulse_max_s=60.0)
    assert rows is not None and 0.09 < len(rows) / len(log.time_s) < 0.2
    for r in segment_runs(log.time_s, log.current_a, 60.0):
        assert r.start in set(rows) and r.stop - 1 in set(rows)
    assert np.array_equal(thinned.voltage_v, log.voltage_v[rows])
    slow = _log(cell, HppcProtocol(soc_levels=(1.0, 0.9)), "slow.csv")
    assert thin_for_fit(slow, 60.0) == (slow, None)


def test_a_10hz_usabc_like_log_identifies_as_its_1hz_copy_and_the_protocol_is_reported(cell):
    fast = _log(cell, SHORT_10HZ, "fast.csv")
    slow_protocol = HppcProtocol(**{**SHORT_10HZ.__dict__, "sample_s": 1.0})
    slow = _log(cell, slow_protocol, "slow.csv")
    a, b = identify_cell([fast], cell), identify_cell([slow], cell)
    # the parameters the TECM uses at the pulses' SOC, T and currents: the same to within
    # what separates two samplings of one cell; R1 and R2 in units of R0, since either can
    # be a branch of under 1 % of R0 here (R1 at SOC 0.9-0.95, where the cell's fast
    # branch is the slower one), whose own relative value is noise
    s = np.repeat([0.72, 0.8, 0.85, 0.9, 0.95], 3)
    cur = np.tile([20.0, 40.0, 60.0], 5)
    pa = a.cell.rc_at_many(s, np.full_like(s, 25.0), cur)[0]
    pb = b.cell.rc_at_many(s, np.full_like(s, 25.0), cur)[0]
    r0, _, _, c1, c2 = (pa / pb - 1).T
    assert np.max(abs(r0)) < 1e-3 and np.max(abs(c2)) < 0.1
    assert np.max(abs(pa[:, 1] - pb[:, 1]) / pb[:, 0]) < 1e-3
    # the fast branch as a 10 s pulse sees it, R1 (1 - exp(-10 s / tau1)), in units of R0
    # (its C1 alone is noise where R1 is under 1 % of R0), and C1 where the branch carries
    # more than that
    step = [p[:, 1] * -np.expm1(-10.0 / (p[:, 1] * p[:, 3])) for p in (pa, pb)]
    assert np.max(abs(step[0] - step[1]) / pb[:, 0]) < 1e-3
    carries = pb[:, 1] > 0.01 * pb[:, 0]
    assert carries.sum() >= 6 and np.max(abs(c1[carries])) < 0.02
    assert np.max(abs(pa[:, 2] - pb[:, 2])) < 0.01 * np.min(pb[:, 0])
    soc = np.linspace(0.72, 0.98, 27)
    ocv_a = a.cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    ocv_b = b.cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    assert np.max(np.abs(ocv_a - ocv_b)) < 2e-4
    seen = a.report["protocol"]["fast.csv"]
    assert seen["sample_s"] == pytest.approx(0.1) and seen["thinned"]
    assert seen["starts_with"].startswith("a rested cell")
    assert seen["levels"] == 4 and seen["soc_step"] == pytest.approx(0.1, abs=1e-3)
    assert seen["discharge_pulse_c_rates"] == [1.0, 3.0]
    assert seen["charge_pulse_c_rates"] == [0.75, 2.25]
    assert seen["soc_step_c_rates"] == [pytest.approx(1 / 3, abs=1e-3)]
    assert seen["pulse_s"] == pytest.approx(10.0, abs=0.2)
    assert b.report["protocol"]["slow.csv"]["thinned"] is None


def _level(ocv0_v: float) -> LevelFit:
    return LevelFit(
        soc0=1.0, temp_c=25.0, ocv0_v=ocv0_v, tau1_rest_s=5.0, tau2_rest_s=30.0,
        r2_rest_ohm=0.0, tau_split_s=30.0, u_end_v=(0.0, 0.0), end_index=0, rmse_v=0.0,
        pulses=[],
    )  # fmt: skip


def test_the_pseudo_ocv_meets_both_rested_ends_and_confines_the_start_mismatch():
    """A step whose measured voltage is the OCV less a constant overpotential and a
    transient that decays as the tie assumes: the pseudo-OCV is the OCV, exactly; the
    start's mismatch is not spread over the step (a linear tie would leave mV there)."""
    t = np.arange(0.0, 1801.0)
    i = np.where(t > 0, 20.0, 0.0)
    soc = 1.0 - np.concatenate([[0.0], np.cumsum(i[1:])]) / 72000.0
    ocv = 3.30 + 0.02 * soc + 0.004 * np.sin(12 * soc)  # a shape no tie could make up
    transient = 0.03 * np.exp(-(t - 2.0) / TIE_DECAY_S)
    v = ocv - 0.07 - transient
    # no R0 and RC branches of 1e-12 Ohm (tau 1 ns): the model removes no overpotential
    zero_rc = lambda s, temp, cur: np.tile([0.0, 1e-12, 1e-12, 1e3, 1e3], (len(s), 1))  # noqa: E731
    load = Run("load", 1, len(t), 20.0, float(t[-1] - t[1]))
    s, got = pseudo_ocv(t, i, v, soc, np.full_like(t, 25.0), load, _level(ocv[2]), ocv[-1],
                        zero_rc, lag_25c_s=0.0)  # fmt: skip
    want = np.interp(s, soc[::-1], ocv[::-1])
    assert got[0] == pytest.approx(ocv[2], abs=1e-12) and got[-1] == pytest.approx(ocv[-1])
    assert np.max(np.abs(got - want)) < 1e-9
    linear = v[2:] + 0.07 + (s - s[-1]) / (s[0] - s[-1]) * (ocv[2] - v[2] - 0.07)
    assert np.max(np.abs(linear - want)) > 5e-3


def test_surface_soc_leads_the_bulk_by_rate_times_tau_and_the_lag_slows_when_cold():
    t = np.arange(0.0, 601.0)
    rate = 1.0 / 3600.0  # 1C
    soc = 0.8 - rate * t
    tau = 30.0
    lead = soc - surface_soc(t, soc, tau)
    assert np.max(np.abs(lead - rate * tau * (1.0 - np.exp(-t / tau)))) < 1e-12
    charge = surface_soc(t, 0.2 + rate * t, tau) - (0.2 + rate * t)  # ahead on charge too
    assert charge[-1] == pytest.approx(rate * tau, rel=1e-6)
    assert np.array_equal(surface_soc(t, soc, 0.0), soc)
    assert soc_lag_s(25.0) == SOC_LAG_25C_S and soc_lag_s(15.0) > soc_lag_s(25.0) > soc_lag_s(45.0)
    assert soc_lag_s(15.0, 0.0) == 0.0


@pytest.mark.parametrize("temp_c", [15.0, 35.0])
def test_the_pseudo_ocv_undoes_the_surface_lead_of_a_sustained_step(temp_c):
    """A 1C step whose voltage is the OCV at the surface SOC (ahead of the bulk by the lag)
    less a constant overpotential: placed at the surface SOC, the pseudo-OCV is the OCV;
    placed at the bulk SOC, it is off by the lead times the OCV's slope (a staging-like
    step here), millivolts."""
    t = np.arange(0.0, 361.0)
    i = np.where(t > 0, 20.0, 0.0)
    soc = 0.8 - np.concatenate([[0.0], np.cumsum(i[1:])]) / 72000.0
    shape = lambda s: 3.30 + 0.02 * s + 0.01 * np.tanh((s - 0.75) / 0.01)  # noqa: E731
    x = surface_soc(t, soc, soc_lag_s(temp_c))
    v = shape(x) - 0.05
    zero_rc = lambda s, temp, cur: np.tile([0.0, 1e-12, 1e-12, 1e3, 1e3], (len(s), 1))  # noqa: E731
    load = Run("load", 1, len(t), 20.0, float(t[-1] - t[1]))
    args = (t, i, v, soc, np.full_like(t, temp_c), load, _level(shape(x[2])), shape(soc[-1]),
            zero_rc)  # fmt: skip
    s, got = pseudo_ocv(*args)
    assert s.min() >= soc[-1] - 1e-12 and np.max(np.abs(got - shape(s))) < 1e-9
    s0, plain = pseudo_ocv(*args, lag_25c_s=0.0)
    assert np.max(np.abs(plain - shape(s0))) > 2e-3


def test_each_ocv_method_sets_what_it_says_and_the_report_names_it(cell):
    """On TECM-made data (no surface lag: `soc_lag_25c_s` 0) the SOC step removes the TECM's
    own overpotential, so its pseudo-OCV is the OCV; the chord is the straight line between the rested points; the
    report says per interval what set it."""
    log = _log(cell, HppcProtocol(soc_levels=(1.0, 0.9, 0.8, 0.7)), "hppc.csv")
    soc = np.round(np.arange(0.705, 0.9, 0.005), 6)
    truth = cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    got = {}
    for method in OCV_METHODS:
        found = identify_cell([log], cell, ocv_method=method, soc_lag_25c_s=0.0)
        got[method] = found.cell.ocv_at_many(soc, np.full_like(soc, 25.0))
        rows = found.report["ocv"]["set_by"]["25.0"]
        assert [r["soc"] for r in rows] == [[0.7, 0.8], [0.8, 0.9], [0.9, 1.0]]
        said = {r["set_by"] for r in rows}
        # the SOC step's R0 (the pulses' end edges) is named where a SOC step is used
        assert ("soc_step_r0" in found.report["ocv"]) == (method in SOC_STEP_METHODS)
        if method == "soc-steps":
            assert said == {"SOC step"}
        elif method == "linear":
            assert said == {"chord of the rested points"}
    assert DEFAULT_OCV_METHOD == "soc-steps"
    assert np.max(np.abs(got["soc-steps"] - truth)) < 2e-4
    rested = [cell.ocv_at(s, 25.0) for s in (0.7, 0.8, 0.9)]
    assert np.allclose(got["linear"], np.interp(soc, [0.7, 0.8, 0.9], rested), atol=2e-4)
    # the bundled cell's OCV has a staging bend between 0.7 and 0.8 that the chord misses
    assert np.max(np.abs(got["linear"] - truth)) > 5 * np.max(np.abs(got["soc-steps"] - truth))
