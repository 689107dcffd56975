"""Level segmentation of an HPPC log and the slow-branch history each relaxation inherits."""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult

from packtherm.models.identification.level_fit import (
    STALL_AFTER_ITERATIONS,
    STALL_ITERATIONS,
    STALL_REL_COST,
    _stop_when_stalled,
    history_profile,
)
from packtherm.models.identification.level_types import LevelFit, PulseFit
from packtherm.models.identification.segments import find_levels, segment_runs
from packtherm.models.protocols.hppc import HppcProtocol
from packtherm.models.protocols.schedule import sample_schedule

PROTOCOL = HppcProtocol(soc_levels=(1.0, 0.9, 0.8))


def _levels(protocol: HppcProtocol = PROTOCOL):
    t, i, _ = sample_schedule(protocol.segments(20.0))
    return t, i, *find_levels(segment_runs(t, i))


def test_each_relaxation_knows_its_load_and_where_the_slow_branch_was_at_rest():
    _, i, levels, skipped = _levels()
    assert len(levels) == 3 and not skipped
    first, second, third = levels
    # the logged end of the full charge (C/10), after the log's opening rest
    assert first.load is not None and first.load.current_a == -0.1 * 20.0
    assert first.load.start > 0 and first.history_start == first.load.start
    assert first.load.stop == first.relax.start
    for level, above in ((second, first), (third, second)):
        assert level.load is not None and level.load.current_a > 0  # the 1C SOC step
        assert level.load.stop == level.relax.start
        # the history starts at the first pulse of the level above, not at the log start
        assert level.history_start == above.pulses[0][0].start
        assert np.all(i[level.load.start : level.load.stop] == level.load.current_a)


def _fit(soc0: float, r2: float, tau2: float, problems=()) -> LevelFit:
    return LevelFit(
        soc0=soc0, temp_c=25.0, ocv0_v=3.3, tau1_rest_s=5.0, tau2_rest_s=tau2, r2_rest_ohm=r2,
        tau_split_s=30.0, u_end_v=(0.0, 0.0), end_index=0, rmse_v=0.0, pulses=[],
        problems=list(problems),
    )  # fmt: skip


def test_history_weight_is_one_over_the_pulses_above_and_falls_linearly_in_soc():
    t, i, levels, _ = _levels()
    level = levels[1]
    soc = (
        PROTOCOL.start_soc
        - np.concatenate([[0.0], np.cumsum(0.5 * (i[1:] + i[:-1]) * np.diff(t))]) / 72000
    )
    w, r2, tau2 = history_profile(soc, level, _fit(1.0, 2e-3, 400.0))
    assert (r2, tau2) == (2e-3, 400.0)
    idx = np.arange(level.history_start - 1, level.relax.start)
    assert np.all(w[idx < level.load.start] == 1.0)
    on_load = w[idx >= level.load.start]
    assert np.all(np.diff(on_load) <= 1e-12) and 0.0 <= on_load[-1] < 0.01
    rested = soc[level.relax.start]
    expect = np.clip((soc[idx[idx >= level.load.start]] - rested) / (1.0 - rested), 0, 1)
    assert np.allclose(on_load, expect)
    # nothing to mix: a level above that failed, or a level without a load
    assert history_profile(soc, level, _fit(1.0, 2e-3, 400.0, ["bad"])) is None
    t, i, bare, _ = _levels(HppcProtocol(soc_levels=(1.0, 0.9), top_charge_soc=0.0))
    assert bare[0].load is None  # a log that opens with the rested full cell
    assert history_profile(np.ones_like(t), bare[0], _fit(1.0, 2e-3, 400.0)) is None


def _feed(costs):
    """How many iterations the stall stop lets a fit with these costs run."""
    stop = _stop_when_stalled()
    for k, c in enumerate(costs, start=1):
        try:
            stop(OptimizeResult(cost=c))
        except StopIteration:
            return k
    return None


def test_a_stalled_fit_ends_after_the_long_ones_limit_and_a_falling_one_runs_on():
    flat = [1.0] * 1000
    assert _feed(flat) == STALL_AFTER_ITERATIONS + 1  # never before a converging fit's span
    # falling by more than the stall threshold over each window: never stopped
    rate = (1.0 - 3.0 * STALL_REL_COST) ** (1.0 / STALL_ITERATIONS)
    assert _feed([rate**k for k in range(1000)]) is None
    # falls fast, then creeps: stopped once a window's gain is below the threshold
    n = STALL_AFTER_ITERATIONS + 50
    creep = [10.0 * 0.95**k for k in range(n)] + [1e-9 * (1 - 1e-6 * k) for k in range(400)]
    assert _feed(creep) == n + STALL_ITERATIONS + 1


def test_merged_relaxation_gives_the_scan_of_every_sample():
    """The relaxation's unfitted samples are merged into single decay steps: the voltage at
    every sample the fit sees is what the full 1 Hz scan gives, for any parameter set,
    here in a cell that cools during the relaxation (tau follows the temperature)."""
    import dataclasses

    from packtherm.deploy import bundled
    from packtherm.drivers.cell_file import load_cell_parameters
    from packtherm.models.identification.level_model import SLOPE_DEFAULTS
    from packtherm.models.identification.level_setup import (
        edge_r0,
        parameters,
        relaxation_window,
        scan_problem,
    )
    from packtherm.models.identification.level_types import FitSettings, LogArrays
    from packtherm.models.protocols.synth import synthesize_hppc

    cell = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
    log = synthesize_hppc(cell, 25.0, PROTOCOL, cooling_w_per_k=0.3)
    arrays = LogArrays(log["time_s"], log["current_a"], log["voltage_v"],
                       log["soc_pct"] / 100.0, log["temp_c"])  # fmt: skip
    level = find_levels(segment_runs(arrays.t, arrays.i))[0][1]
    settings = FitSettings()
    window = relaxation_window(arrays.t, level, settings)
    every = dataclasses.replace(window, r_fit=np.arange(level.relax.start, level.relax.stop))
    fits = edge_r0(arrays, level)
    merged = scan_problem(arrays, level, window, fits, None, {})
    full = scan_problem(arrays, level, every, fits, None, {})
    assert merged.merged is not None and full.merged is None
    assert len(merged.idx) < len(full.idx) / 5  # a long relaxation, a few fitted samples
    assert np.ptp(arrays.temp_c[level.relax.start : level.relax.stop]) > 0.01  # it cools
    vec, _ = parameters(arrays, level, window, merged, fits, settings, None, {})
    rng = np.random.default_rng(3)
    lo, hi = vec.bounds()
    first = vec.index("r1_0")
    for _ in range(5):
        x = vec.start() * np.exp(0.3 * rng.normal(size=len(lo)))
        x = np.clip(x, lo, hi)
        d = {**vec.unpack(x, SLOPE_DEFAULTS), "alpha": 0.05, "beta1": 2.0, "alpha2": -0.03}
        v_merged = merged.simulate(d, merged.pulse_rows(x, first))[0]
        v_full = full.simulate(d, full.pulse_rows(x, first))[0]
        at = np.searchsorted(full.idx, merged.idx)
        assert np.max(np.abs(v_merged - v_full[at])) < 1e-13


def test_the_slow_history_kept_between_evaluations_is_the_one_for_these_parameters():
    """The history's U2 is kept for the last (tau2, C2, alpha2): every value handed out is
    the one a fresh scan gives for the parameters asked, in any order of asking."""
    import dataclasses

    from packtherm.models.cell.exact_steps import rc_scan
    from packtherm.models.identification.level_model import SlowHistory
    from packtherm.models.identification.level_setup import edge_r0, relaxation_window, scan_problem
    from packtherm.models.identification.level_types import FitSettings, LogArrays

    t, i, levels, _ = _levels()
    n = len(t)
    arrays = LogArrays(t, i, np.full(n, 3.3), np.linspace(1.0, 0.7, n), np.full(n, 25.0))
    level = levels[1]
    window = relaxation_window(t, level, FitSettings())
    rng = np.random.default_rng(8)
    steps = 300
    hist = SlowHistory(
        i0=rng.uniform(0, 40, steps), i1=rng.uniform(0, 40, steps), dt=np.ones(steps),
        d_temp=rng.uniform(-1, 1, steps), weight=np.linspace(1, 0, steps), r2_above_ohm=2e-4,
        tau2_above_s=300.0,
    )  # fmt: skip
    base = scan_problem(arrays, level, window, edge_r0(arrays, level), None, {})
    problem = dataclasses.replace(base, history=hist)

    def fresh(tau2, c2, alpha2):
        ft = np.maximum(1.0 + alpha2 * hist.d_temp, 1e-3)
        r2 = ((1 - hist.weight) * (tau2 / c2) + hist.weight * hist.r2_above_ohm) * ft
        tau = ((1 - hist.weight) * tau2 + hist.weight * hist.tau2_above_s) * ft
        return rc_scan(0.0, hist.i0, hist.i1, r2, tau, hist.dt)[-1]

    asks = [(400.0, 1e6, 0.0), (400.0, 2e6, 0.0), (400.0, 1e6, 0.0), (200.0, 1e6, 0.02)] * 2
    got = [problem._u2_entering({"tau2r": a, "c2": b, "alpha2": c}) for a, b, c in asks]
    assert got == [fresh(*a) for a in asks]
    assert len(set(got)) == 3  # three different parameter sets, three different values


def test_a_refit_without_the_failed_pulses_that_fails_itself_keeps_the_first_fit(monkeypatch):
    """The refit leaves failed pulses out (their R1, tau1 held at the others' medians); if
    that refit does not converge where the first fit did, it distorts the good pulses more
    than the failed ones did (long-pulses' SOC 0.1 levels), so the first fit stands."""
    import dataclasses

    from packtherm.models.identification import level_fit as lf

    def pulse(problems=()):
        return PulseFit(index=0, current_a=10.0, soc=0.1, soc_r0=0.1, temp_c=25.0,
                           temp_r0_c=25.0, r0_ohm=3e-3, r0_start_ohm=3e-3, r0_end_ohm=3e-3,
                           problems=list(problems))  # fmt: skip

    first = dataclasses.replace(_fit(0.1, 2e-4, 300.0), pulses=[pulse(), pulse(["R^2 low"])])
    stalled = dataclasses.replace(_fit(0.1, 2e-4, 300.0, ["least squares did not converge"]),
                                  pulses=[pulse(["no"]), pulse(["no"])])  # fmt: skip
    converged = dataclasses.replace(_fit(0.1, 2e-4, 300.0), pulses=[pulse(), pulse(["left"])])
    calls = []

    def run(first_fit, refit):
        def fake(log, level, settings, exclude=None, **kwargs):
            calls.append(exclude)
            return refit if exclude else first_fit

        monkeypatch.setattr(lf, "fit_level", fake)
        return lf.fit_level_robust(None, None, lf.FitSettings())

    assert run(first, stalled) is first
    assert set(calls[-1]) == {1}  # the refit left out the failed pulse only
    assert run(first, converged) is converged
    failed_first = dataclasses.replace(first, problems=["tau2 at its upper bound"])
    assert run(failed_first, stalled) is stalled  # nothing better to keep
