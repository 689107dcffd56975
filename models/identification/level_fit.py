"""Fit one SOC level of an HPPC log: its relaxation and pulses with the TECM's 2-RC equations.

One `scipy.optimize.least_squares` problem per level, with bounds (`level_model` holds the
equations): the exact 2-RC discretisation (linear current over each step, as `Tecm`) runs
through the level's relaxation and pulses, so the polarisation each pulse inherits from
the ones before is modelled, not ignored (with 40 s rests and tau2 of minutes it never
relaxes):

* each pulse has its own R1 and tau1 (fast branch); the slow branch has one C2 per level
  and the relaxation's tau2, so R2 = tau2 / C2 (its current dependence is not
  identifiable from this protocol). The slow branch's voltage entering the relaxation is
  not a free amplitude: it is what the current since that branch was last at rest (the
  level above's pulses and the SOC step, a 1C load of ~6 min) left in it, simulated with
  R2 and tau2 linear in SOC from the level above's to this level's. So R2 is pinned by
  the long-time response (the relaxation after minutes of load), as a drive needs it. A
  10 s pulse alone sees only the slow branch's early ramp (U2 ~ I t / C2); in a physics
  cell that ramp also holds faster diffusion, and R2 = tau2 / C2 from it alone
  overstates the slow overpotential several-fold (tenfold at some SOC of the DFN cell);
* R0 of each pulse is the mean of its two instantaneous voltage steps (start and end
  edge): the start edge sees the rested surface, the end edge the surface after 10 s of
  current (lower R0 on discharge, higher on charge in a physics cell); a drive's current
  changes every few seconds, so the R0 it sees lies between;
* the rests share tau1_rest and tau2_rest; the relaxation before the pulses (an hour in
  the protocol) pins tau2 and the rested OCV. The bound between the branches (tau1 <
  split <= tau2) comes from a pre-fit of that relaxation (tau2 >= 3 tau1), since it
  depends on the cell; tau2 is bounded above by a third of the relaxation, so the slow
  branch cannot stand in for the OCV slope;
* the level's OCV and parameters drift with SOC and temperature over its pulses (the SOC
  falls by up to 2 % and the cell warms; unmodelled, those drifts leak into C2), see
  `level_model`.

Every pulse gets R^2 and RMSE over its pulse and following rest. A pulse that fails (bad
R^2, non-positive R0, a level that did not converge or whose tau2 hits its upper bound)
is marked with the reason; `fit_level_robust` refits its level without it (its R1, tau1
held at the level's median), and the caller fills its grid node by interpolation. Active
constraints that are not failures (a branch that vanishes or merges) are kept as notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .level_model import SLOPE_DEFAULTS, LevelProblem, MergedRests, SlowHistory, slow_tau
from .param_vector import ParameterVector
from .segments import IdentificationError, Level

VANISHED_R2_FRACTION = 0.01  # R2 below this fraction of R0: the slow branch is absent
VANISHED_R1_FRACTION = 1e-3  # R1 below this fraction of R0: the fast branch is absent
CURVATURE_SOC = 0.025  # pulses moving SOC further from s0 add the OCV's curvature there
# a level fit converges within ~3 evaluations per parameter (at most 88 for 29 parameters
# on packtherm's protocol); one that has not after 15 will not, and took half a minute
MAX_NFEV_PER_PARAMETER = 15
STALL_AFTER_ITERATIONS = 150  # beyond what a converging level fit needs (<= ~100 measured),
STALL_ITERATIONS = 20  # a fit whose cost fell by less than STALL_REL_COST over this many
STALL_REL_COST = 1e-3  # iterations ends there, still reported as not converged


class LogArrays(NamedTuple):
    """An HPPC log's arrays as the fit uses them (SOC as a fraction)."""

    t: NDArray[np.float64]
    i: NDArray[np.float64]
    v: NDArray[np.float64]
    soc: NDArray[np.float64]
    temp_c: NDArray[np.float64]


@dataclass(frozen=True)
class FitSettings:
    """Bounds and acceptance thresholds of the pulse fits."""

    pulse_max_s: float = 120.0
    tau1_min_s: float = 0.1
    tau_ratio_min: float = 3.0  # tau2 >= 3 tau1 in the relaxation pre-fit
    default_split_s: float = 60.0  # tau1 < split < tau2 when no relaxation shows it
    tau2_max_relax_fraction: float = 1.0 / 3.0
    tau2_max_s: float = 3000.0
    r_max_ohm: float = 1.0
    min_r_squared: float = 0.999
    relax_samples: int = 80


@dataclass
class PulseFit:
    """Identified values of one pulse and the quality of its fit."""

    index: int  # row of the pulse's first sample in the log (0-based data row)
    current_a: float
    soc: float  # mean SOC over the pulse (RC parameters)
    soc_r0: float  # mean SOC of the two edges (R0)
    temp_c: float  # mean over the pulse (RC parameters)
    temp_r0_c: float  # mean temperature of the two edges (R0)
    r0_ohm: float  # mean of the two edges
    r0_start_ohm: float  # from the step at the pulse start (rested surface)
    r0_end_ohm: float  # from the step at the pulse end (surface after the pulse)
    r1_ohm: float = math.nan
    r2_ohm: float = math.nan
    c1_f: float = math.nan
    c2_f: float = math.nan
    tau1_s: float = math.nan
    tau2_s: float = math.nan
    rmse_v: float = math.nan
    r_squared: float = math.nan
    slow_branch_vanished: bool = False  # R2 negligible (< 1 % of R0): C2 meaningless
    problems: list[str] = field(default_factory=list)  # why the pulse failed
    notes: list[str] = field(default_factory=list)  # active constraints, not failures

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def fast_branch_vanished(self) -> bool:
        """R1 negligible (< 0.1 % of R0, e.g. at its lower bound): C1 = tau1 / R1 is then
        meaningless (1e8 F at the bound) and must not steer the C1 table."""
        return bool(self.r1_ohm < VANISHED_R1_FRACTION * self.r0_ohm)


@dataclass
class LevelFit:
    """Fit of one level: rested OCV and the pulses."""

    soc0: float
    temp_c: float
    ocv0_v: float
    tau1_rest_s: float
    tau2_rest_s: float
    r2_rest_ohm: float  # tau2_rest / C2
    tau_split_s: float  # the bound between the fast and the slow branch
    u_end_v: tuple[float, float]  # RC voltages at the level's last sample
    end_index: int
    rmse_v: float
    pulses: list[PulseFit]
    k_below_v: float = 0.0  # local OCV slope below soc0 (V per unit SOC)
    k_above_v: float = 0.0
    q_below_v: float = 0.0  # and curvature (V per unit SOC^2), where the pulses reach far
    q_above_v: float = 0.0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def ocv_near(self, soc: float) -> float:
        """The level's local OCV model at `soc` (meaningful within its pulses' SOC range)."""
        ds = soc - self.soc0
        below, above = min(ds, 0.0), max(ds, 0.0)
        return (
            self.ocv0_v + self.k_below_v * below + self.k_above_v * above
            + self.q_below_v * below**2 + self.q_above_v * above**2
        )  # fmt: skip


@dataclass(frozen=True)
class HeldSlowBranch:
    """A slow branch taken from a neighbouring level (for a level whose rest before the
    pulses is flat, or does not describe them): the pulses' early ramp alone would set C2."""

    tau2_s: float
    c2_f: float
    tau_split_s: float


def relaxation_is_informative(v: NDArray, level: Level, min_change_v: float = 2e-5) -> bool:
    """Whether the rest before the level's pulses shows a relaxation (pins tau2)."""
    r = level.relax
    return (
        r is not None and r.stop - r.start >= 10 and abs(v[r.stop - 1] - v[r.start]) > min_change_v
    )


def fit_level(
    log: LogArrays,
    level: Level,
    settings: FitSettings,
    held: HeldSlowBranch | None = None,
    exclude: dict[int, tuple[float, float]] | None = None,
    slow_profile: tuple[NDArray, float, float] | None = None,
    tie_history: bool = True,
) -> LevelFit:
    """Fit one level (see the module docstring).

    `held` holds the slow branch and the bound between the branches at a neighbour's.
    `exclude` maps pulses left out of the residual to the (R1, tau1) they are held at.
    `slow_profile` (`history_profile`) mixes the level above into the slow branch's
    history before the relaxation; without it that history has this level's R2 and tau2
    throughout. `tie_history=False` leaves the slow branch's voltage entering the
    relaxation free (a relaxation that does not describe the pulses).
    """
    exclude = exclude or {}
    window = _relaxation_window(log.t, level, settings)
    fits = _edge_r0(log, level)
    history = _slow_history(log, level, window, slow_profile) if tie_history else None
    problem = _problem(log, level, window, fits, history, exclude)
    vector, split = _parameters(log, level, window, problem, fits, settings, held, exclude)
    lo, hi = vector.bounds()
    x0 = vector.start()
    y = log.v[problem.idx[1:]]

    first = vector.index("r1_0")

    def residual(x):
        v_scan = problem.simulate(vector.unpack(x, SLOPE_DEFAULTS), problem.pulse_rows(x, first))[0]
        return (v_scan[1:] - y)[problem.keep]

    sol = least_squares(
        residual, x0, bounds=(lo, hi), x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12,
        max_nfev=MAX_NFEV_PER_PARAMETER * len(x0), callback=_stop_when_stalled(),
    )  # fmt: skip
    return _diagnose(log, level, window, problem, vector, split, fits, sol, settings, held, exclude)


def _stop_when_stalled():
    """A `least_squares` callback that ends a long fit whose cost has stopped falling.

    Measured on the long-pulses protocol: 9 of 63 level fits of a log crept on to the
    iteration limit (450), within 0.5 % of their final cost after ~90 iterations, and took
    90 % of the log's two minutes. A fit that converges takes at most ~100 iterations on
    every protocol measured, so none is stopped here.
    """
    costs: list[float] = []

    def callback(intermediate_result) -> None:
        costs.append(float(intermediate_result.cost))
        if len(costs) > STALL_AFTER_ITERATIONS:
            before = costs[-1 - STALL_ITERATIONS]
            if before - costs[-1] < STALL_REL_COST * before:
                raise StopIteration

    return callback


@dataclass(frozen=True)
class _Window:
    """The relaxation samples the fit uses and the rested instant."""

    r_fit: NDArray[np.int64]  # log-spaced samples of the relaxation
    relax_len_s: float
    n0: int  # the rested instant before the first pulse
    t_origin: float
    m0: int  # first sample of the scan
    tau2_max_s: float


def _relaxation_window(t: NDArray, level: Level, s: FitSettings) -> _Window:
    relax, pulses = level.relax, level.pulses
    if relax is not None and relax.stop - relax.start >= 2:
        r_idx = np.arange(relax.start, relax.stop)
        tr_all = t[r_idx] - t[relax.start]
        want = np.geomspace(max(tr_all[1], 1e-3), tr_all[-1], s.relax_samples)
        r_fit = r_idx[np.unique(np.clip(np.searchsorted(tr_all, want), 0, len(r_idx) - 1))]
        relax_len = float(tr_all[-1])
        n0 = relax.stop - 1
        t_origin = t[relax.start]
    else:
        r_fit = np.array([], dtype=int)
        relax_len = 0.0
        n0 = pulses[0][0].start - 1
        t_origin = t[max(n0, 0)]
    if n0 < 0:
        raise IdentificationError(f"pulse at data row {pulses[0][0].start + 2} starts the log")
    tau2_max = max(min(s.tau2_max_s, s.tau2_max_relax_fraction * relax_len), 300.0)
    m0 = relax.start if relax is not None and len(r_fit) else n0
    return _Window(r_fit, relax_len, n0, float(t_origin), int(m0), tau2_max)


def _edge_r0(log: LogArrays, level: Level) -> list[PulseFit]:
    """Each pulse's R0 from its two instantaneous voltage steps, each taken at the SOC and
    temperature of the step's start (as the TECM does)."""
    _, i, v, soc, temp_c = log
    fits: list[PulseFit] = []
    for p, _ in level.pulses:
        a, e, b = p.start, p.stop - 1, p.stop
        r0_start = float((v[a - 1] - v[a]) / (i[a] - i[a - 1]))
        r0_end = float((v[b] - v[e]) / (i[e] - i[b]))
        fits.append(
            PulseFit(
                index=p.start,
                current_a=p.current_a,
                soc=float(np.mean(soc[p.start : p.stop])),
                soc_r0=float(0.5 * (soc[a - 1] + soc[e - 1])),
                temp_c=float(np.mean(temp_c[p.start : p.stop])),
                temp_r0_c=float(0.5 * (temp_c[a - 1] + temp_c[e - 1])),
                r0_ohm=0.5 * (r0_start + r0_end),
                r0_start_ohm=r0_start,
                r0_end_ohm=r0_end,
            )
        )
    return fits


def _slow_history(
    log: LogArrays, level: Level, w: _Window, slow_profile: tuple[NDArray, float, float] | None
) -> SlowHistory | None:
    """The slow branch's history from rest to the relaxation, when the level has one."""
    load, relax = level.load, level.relax
    if load is None or load.start == 0 or relax is None or w.m0 != relax.start:
        return None
    l_idx = level.history_samples()
    weight, r2, tau2 = slow_profile if slow_profile is not None else (0.0, 0.0, 0.0)
    d_temp = log.temp_c - log.temp_c[w.n0]
    return SlowHistory(
        i0=log.i[l_idx[:-1]],
        i1=log.i[l_idx[1:]],
        dt=np.diff(log.t[l_idx]),
        d_temp=d_temp[l_idx[:-1]],  # the cell warms over the SOC step
        weight=weight,
        r2_above_ohm=r2,
        tau2_above_s=tau2,
    )


def _problem(
    log: LogArrays,
    level: Level,
    w: _Window,
    fits: list[PulseFit],
    history: SlowHistory | None,
    exclude: dict[int, tuple[float, float]],
) -> LevelProblem:
    """The scan over the relaxation and the pulses: steps n -> n+1 from m0 to stop - 1,
    the relaxation's unfitted samples merged away (`MergedRests`); the samples of
    `exclude`d pulses are left out of the residual."""
    t, i, _, soc, temp_c = log
    pulses, m0, n0 = level.pulses, w.m0, w.n0
    stop = level.stop
    idx = np.arange(m0, stop)
    cls = np.full(stop - m0, -1, dtype=int)  # pulse number of each sample, -1 in rests
    for j, (p, _) in enumerate(pulses):
        cls[p.start - m0 : p.stop - m0] = j
    keep = np.zeros(len(idx) - 1, dtype=bool)  # residual samples idx[1:]
    keep[w.r_fit[w.r_fit > m0] - m0 - 1] = True  # log-spaced samples of the relaxation
    keep[n0 - m0 :] = True  # every sample from the rested instant on
    for p, _ in pulses:
        keep[p.start - m0 - 1] = False  # first sample of a pulse: ramp step in linear hold
    for j in exclude:  # a failed pulse: its samples do not steer the others' parameters
        p, r = pulses[j]
        keep[p.start - m0 - 1 : r.stop - m0 - 1] = False
    s_rel = soc - soc[n0]
    d_temp = temp_c - temp_c[n0]  # temperature relative to the rested instant
    held = _held_samples(keep, cls, n0 - m0)
    merged = _merged_rests(held, np.diff(t[idx]), s_rel[idx[:-1]], d_temp[idx[:-1]])
    idx, keep, cls = idx[held], keep[held[1:] - 1], cls[held]
    step_cls = np.maximum(cls[1:], cls[:-1])  # a step touching a pulse belongs to it
    c = np.maximum(step_cls, 0)
    r0_samples = np.zeros(len(idx))
    s_end_samples = np.zeros(len(idx))
    t_end_samples = np.zeros(len(idx))
    for j, f in enumerate(fits):
        on = cls == j
        r0_samples[on] = f.r0_ohm
        s_end_samples[on] = f.soc_r0 - soc[n0]
        t_end_samples[on] = f.temp_r0_c - temp_c[n0]
    s_mid = np.array([f.soc - soc[n0] for f in fits])
    t_mid = np.array([f.temp_c - temp_c[n0] for f in fits])
    s_step, temp_step = s_rel[idx[:-1]], d_temp[idx[:-1]]
    return LevelProblem(
        idx=idx,
        keep=keep,
        i_idx=i[idx],
        i0=i[idx[:-1]],
        i1=i[idx[1:]],
        dt=np.diff(t[idx]),
        rest=step_cls < 0,
        pulse_of_step=c,
        s_idx=s_rel[idx],
        s_step=s_step,
        temp_idx=d_temp[idx],
        temp_step=temp_step,
        s_mid_step=s_mid[c],
        t_mid_step=t_mid[c],
        r0_samples=r0_samples,
        s_r0=np.concatenate([s_rel[idx[:1]], s_step]),
        t_r0=np.concatenate([d_temp[idx[:1]], temp_step]),
        s_end_samples=s_end_samples,
        t_end_samples=t_end_samples,
        n_pulses=len(pulses),
        history=history,
        merged=merged,
    )


def _held_samples(keep: NDArray[np.bool_], cls: NDArray[np.int64], n_rested: int) -> NDArray:
    """Scan positions the merged scan keeps: the first, every fitted sample, every sample
    from the rested instant on and both ends of every step that touches a pulse."""
    held = np.zeros(len(cls), dtype=bool)
    held[0] = True
    held[1:] |= keep
    held[n_rested:] = True
    in_pulse = np.maximum(cls[1:], cls[:-1]) >= 0
    held[:-1] |= in_pulse
    held[1:] |= in_pulse
    return np.flatnonzero(held)


def _merged_rests(held: NDArray, dt: NDArray, s_step: NDArray, temp_step: NDArray):
    """The `MergedRests` of the steps between held positions, or None if none is merged."""
    gaps = np.diff(held)
    steps = np.flatnonzero(gaps > 1)
    if not len(steps):
        return None
    fine = np.concatenate([np.arange(held[k], held[k + 1]) for k in steps])
    starts = np.concatenate([[0], np.cumsum(gaps[steps])[:-1]])
    return MergedRests(steps, starts, dt[fine], s_step[fine], temp_step[fine])


def _parameters(
    log: LogArrays,
    level: Level,
    w: _Window,
    problem: LevelProblem,
    fits: list[PulseFit],
    s: FitSettings,
    held: HeldSlowBranch | None,
    exclude: dict[int, tuple[float, float]],
) -> tuple[ParameterVector, float]:
    """The level's parameters with start values and bounds, and the branch split (s).

    Order: ocv0, u10, (u20), tau1r, tau2r, c2, the slopes the data can show, then (R1,
    tau1) per pulse. The start comes from a pre-fit of the relaxation where it has one.
    """
    t, v, temp_c = log.t, log.v, log.temp_c
    tr = t[w.r_fit] - w.t_origin
    g = _relax_guess(tr, v[w.r_fit], s, w.tau2_max_s) if len(w.r_fit) and held is None else None
    if held is not None:
        split = held.tau_split_s
    elif g is not None:
        split = math.sqrt(g[3] * g[4])  # between the two time constants of the relaxation
    else:
        split = s.default_split_s
    vec = ParameterVector()
    start = [float(v[w.n0]), 0.0, 0.0, 0.3 * split, min(3.0 * split, w.tau2_max_s)]
    if g is not None:
        start = [float(a) for a in g]
    vec.add("ocv0", start[0], 0.0, 10.0)
    vec.add("u10", start[1], -1.0, 1.0)
    vec.add("u20", start[2], -1.0, 1.0)
    vec.add("tau1r", start[3], s.tau1_min_s, split)
    vec.add("tau2r", start[4], split, w.tau2_max_s)
    vec.add("c2", 3e5, 1e2, 1e9)
    if held is not None:  # the short rests alone cannot pin tau2
        vec.hold("tau2r", held.tau2_s)
        vec.hold("c2", held.c2_f)
    if problem.history is not None:
        # U2 entering the relaxation is what the history left in it, not a free amplitude:
        # otherwise only the pulses' early ramp sets C2, and R2 = tau2 / C2 extrapolates a
        # slow overpotential that the relaxation after the step lacks
        vec.remove("u20")
    rows = np.arange(problem.idx[0], problem.idx[-1] + 1)  # every sample the scan spans
    s_rel = log.soc[rows] - log.soc[w.n0]
    d_temp = temp_c - temp_c[w.n0]
    warms = bool(np.any(np.abs(d_temp[np.concatenate([w.r_fit, rows])]) > 1e-3))
    if problem.history is not None:
        warms = warms or bool(np.any(np.abs(problem.history.d_temp) > 1e-3))
    moves = bool(np.any(np.abs(s_rel) > 1e-6))
    # OCV slopes below/above s0 (V per unit SOC); relative SOC slopes of the rest time
    # constants (beta1, beta2) and of the resistances within a pulse (gamma)
    for present, name, limit in (
        (bool(np.any(s_rel < -1e-6)), "k_below", 100.0),
        (bool(np.any(s_rel > 1e-6)), "k_above", 100.0),
        (bool(np.any(s_rel < -CURVATURE_SOC)), "q_below", 1e4),
        (bool(np.any(s_rel > CURVATURE_SOC)), "q_above", 1e4),
        (moves, "beta1", 50.0),
        (moves, "beta2", 50.0),
        (moves, "gamma", 50.0),
        (warms, "theta", 0.1),  # OCV temperature coefficient (V/K)
        (warms, "alpha", 0.5),  # relative temperature slope of R1 and tau1 (1/K)
        (warms, "alpha2", 0.5),  # of R2 and tau2 (1/K): its own, diffusion is not kinetics
        (warms, "alpha0", 0.5),  # relative temperature slope of R0 (1/K)
    ):
        if present:
            vec.add(name, 0.0, -limit, limit)
    for j, (p, _) in enumerate(level.pulses):
        if j in exclude:
            r1_held, tau1_held = exclude[j]
            vec.add_held(f"r1_{j}", r1_held)
            vec.add_held(f"tau1_{j}", min(max(tau1_held, s.tau1_min_s), split))
            continue
        r_pol = max((v[p.start - 1] - v[p.stop - 1]) / p.current_a - fits[j].r0_ohm, 1e-5)
        tau1 = 0.3 * split
        vec.add(f"r1_{j}", r_pol / (1.0 - math.exp(-p.duration_s / tau1)), 1e-7, s.r_max_ohm)
        vec.add(f"tau1_{j}", tau1, s.tau1_min_s, split)
    return vec, split


def _relax_guess(tr: NDArray, vr: NDArray, s: FitSettings, tau2_max: float):
    """OCV0, U1_0, U2_0, tau1, tau2 from the relaxation alone, or None if it is flat.

    tau2 = rho tau1 with rho >= tau_ratio_min keeps the branches ordered without fixing
    where the fast one ends: that depends on the cell (the TECM default has ~15 s and
    ~300 s, a physics LFP cell ~10 s and ~100-400 s).
    """
    span = float(vr[-1] - vr[0])
    if abs(span) < 1e-5 or len(tr) < 10:
        return None
    lo = [0.0, -1.0, -1.0, s.tau1_min_s, s.tau_ratio_min]
    hi = [10.0, 1.0, 1.0, tau2_max / s.tau_ratio_min, tau2_max / s.tau1_min_s]

    def res(x):
        return x[0] - x[1] * np.exp(-tr / x[3]) - x[2] * np.exp(-tr / (x[3] * x[4])) - vr

    best = None
    for tau1, rho in ((3.0, 10.0), (15.0, 20.0), (50.0, 10.0)):
        x0 = np.clip([vr[-1], 0.5 * span, 0.5 * span, tau1, rho], np.array(lo) + 1e-9,
                     np.array(hi) - 1e-9)  # fmt: skip
        sol = least_squares(res, x0, bounds=(lo, hi), x_scale=[1e-3, 1e-3, 1e-3, 1.0, 1.0])
        if best is None or sol.cost < best.cost:
            best = sol
    ocv0, a1, a2, tau1, rho = best.x
    return np.array([ocv0, a1, a2, tau1, min(tau1 * rho, tau2_max)])


def _diagnose(
    log: LogArrays,
    level: Level,
    w: _Window,
    problem: LevelProblem,
    vec: ParameterVector,
    split: float,
    fits: list[PulseFit],
    sol,
    s: FitSettings,
    held: HeldSlowBranch | None,
    exclude: dict[int, tuple[float, float]],
) -> LevelFit:
    """The level's result from the solution: values per pulse, quality, problems, notes."""
    d = vec.unpack(sol.x, SLOPE_DEFAULTS)
    pp = problem.pulse_rows(sol.x, vec.index("r1_0"))
    v_scan, u1, u2 = problem.simulate(d, pp)
    lo_a, hi_a = vec.bounds()
    level_fit = LevelFit(
        soc0=float(log.soc[w.n0]),
        temp_c=float(log.temp_c[w.n0]),
        ocv0_v=float(d["ocv0"]),
        tau1_rest_s=float(d["tau1r"]),
        tau2_rest_s=float(d["tau2r"]),
        r2_rest_ohm=float(d["tau2r"] / d["c2"]),
        tau_split_s=float(split),
        u_end_v=(float(u1[-1]), float(u2[-1])),
        end_index=level.stop - 1,
        rmse_v=float(np.sqrt(np.mean(sol.fun**2))),
        pulses=fits,
        k_below_v=float(d["k_below"]),
        k_above_v=float(d["k_above"]),
        q_below_v=float(d["q_below"]),
        q_above_v=float(d["q_above"]),
    )
    _level_diagnostics(level_fit, d, sol, lo_a[vec.index("tau2r")], hi_a[vec.index("tau2r")],
                       lo_a[vec.index("c2")], fits, held)  # fmt: skip
    err = v_scan - log.v[problem.idx]
    for j, (p, r) in enumerate(level.pulses):
        f = fits[j]
        r1, tau1 = pp[j]
        s_mid, t_mid = f.soc - log.soc[w.n0], f.temp_c - log.temp_c[w.n0]
        tau2 = float(slow_tau(d, s_mid, t_mid))
        f.r1_ohm, f.tau1_s, f.c1_f = float(r1), float(tau1), float(tau1 / r1)
        f.c2_f, f.tau2_s, f.r2_ohm = float(d["c2"]), float(tau2), float(tau2 / d["c2"])
        # the pulse (after its first sample) and its rest
        a, b = problem.position(p.start) + 1, problem.position(r.stop - 1) + 1
        e = err[a:b]
        vv = log.v[problem.idx[a:b]]
        f.rmse_v = float(np.sqrt(np.mean(e**2)))
        ss_tot = float(np.sum((vv - vv.mean()) ** 2))
        f.r_squared = 1.0 - float(np.sum(e**2)) / ss_tot if ss_tot > 0 else math.nan
        f.problems.extend(level_fit.problems)
        f.notes.extend(level_fit.notes)
        for name, val in (("R1", r1), ("tau1", tau1)):
            col = vec.index(f"{name.lower()}_{j}")
            if j not in exclude and _at_bound(val, lo_a[col], hi_a[col]):
                f.notes.append(f"{name} at its bound ({val:.4g})")  # a branch vanishes or merges
        if not f.r0_ohm > 0:
            f.problems.append(f"R0 from the voltage step is not positive ({f.r0_ohm:.4g} ohm)")
        if not f.r_squared >= s.min_r_squared:
            f.problems.append(f"R^2 {f.r_squared:.5f} below {s.min_r_squared}")
        if j in exclude:
            f.problems.append("left out of the level fit after failing in the first pass")
    return level_fit


def _level_diagnostics(
    level_fit: LevelFit,
    d: dict[str, float],
    sol,
    tau2_lo: float,
    tau2_hi: float,
    c2_lo: float,
    fits: list[PulseFit],
    held: HeldSlowBranch | None,
) -> None:
    """Problems (failures) and notes (active constraints) of the level as a whole."""
    if sol.status <= 0:
        level_fit.problems.append(f"least squares did not converge ({sol.message})")
    if held is None and d["tau2r"] >= tau2_hi * (1 - 1e-3):
        level_fit.problems.append(
            f"tau2 at its upper bound ({d['tau2r']:.1f} s): the slow branch stands in for the "
            "OCV slope"
        )
    elif held is None and d["tau2r"] <= tau2_lo * (1 + 1e-3):
        level_fit.notes.append(
            f"tau2 at the branch split ({d['tau2r']:.1f} s): the two time constants merge"
        )
    r2_rest = d["tau2r"] / d["c2"]
    r0_level = float(np.mean([f.r0_ohm for f in fits]))
    vanished = held is None and r2_rest < VANISHED_R2_FRACTION * r0_level
    for f in fits:
        f.slow_branch_vanished = vanished
    if vanished:
        level_fit.notes.append(
            f"R2 {r2_rest * 1e6:.3g} uOhm is below {VANISHED_R2_FRACTION:.0%} of R0: the slow "
            "branch vanishes here, its C2 is meaningless"
        )
    elif held is None and d["c2"] <= c2_lo * (1 + 1e-3):
        level_fit.problems.append(f"C2 at its lower bound ({d['c2']:.4g} F)")


def history_profile(
    soc: NDArray, level: Level, before: LevelFit
) -> tuple[NDArray, float, float] | None:
    """How the slow branch's history before `level`'s relaxation mixes in the level
    `before` (the one above): per step, a weight w (1 over its pulses, then falling
    linearly in SOC to 0 at this level over the SOC step), and its R2 and tau2; the step's
    values are (1 - w) * this level's + w * those. None when there is nothing to mix."""
    if level.load is None or level.relax is None or before.problems:
        return None
    idx = level.history_samples()[:-1]  # the first sample of each step
    span = before.soc0 - soc[level.relax.start]
    if span <= 1e-9:
        return None
    w = np.clip((soc[idx] - soc[level.relax.start]) / span, 0.0, 1.0)
    w[idx < level.load.start] = 1.0
    return w, before.r2_rest_ohm, before.tau2_rest_s


def fit_level_robust(log: LogArrays, level: Level, settings: FitSettings, **kwargs) -> LevelFit:
    """`fit_level`, then again without the pulses that failed on their own (bad R^2 or R0;
    if every pulse looks bad, those with an RMSE over 3x the median), so one corrupt pulse
    does not distort the parameters of the other pulses of its level; unless that refit
    fails where the first fit did not."""
    fit = fit_level(log, level, settings, **kwargs)
    bad = frozenset(j for j, f in enumerate(fit.pulses) if f.problems)
    if len(bad) == len(fit.pulses):
        rmse = np.array([f.rmse_v for f in fit.pulses])
        bad = frozenset(np.nonzero(rmse > 3.0 * np.median(rmse))[0].tolist())
    if not bad or len(bad) == len(fit.pulses):
        return fit
    good = [f for j, f in enumerate(fit.pulses) if j not in bad]
    held = (float(np.median([f.r1_ohm for f in good])), float(np.median([f.tau1_s for f in good])))
    refit = fit_level(log, level, settings, **kwargs, exclude=dict.fromkeys(bad, held))
    if refit.problems and not fit.problems:
        # the left-out pulses' current still flows, their (R1, tau1) held at the others'
        # medians; where that cannot carry their polarisation the refit does not converge
        # and distorts the others more than the failed pulses did (long-pulses, SOC 0.1:
        # 0.5C pulses at R^2 0.9992 in the first fit, 0.9988 in a refit that ran out of
        # evaluations): the first fit stands, its failed pulses failed
        return fit
    return refit


def _at_bound(x: float, lo: float, hi: float) -> bool:
    return bool(x <= lo * (1 + 1e-3) + 1e-12 or x >= hi * (1 - 1e-3))
