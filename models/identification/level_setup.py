"""Setting up one level's fit: the relaxation window, each pulse's R0 from its voltage
edges, the slow branch's history, the scan the 2-RC equations run through (`LevelProblem`)
and the parameter vector with its start values and bounds (see `level_fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .level_model import LevelProblem, MergedRests, SlowHistory
from .level_types import CURVATURE_SOC, FitSettings, HeldSlowBranch, LogArrays, PulseFit
from .param_vector import ParameterVector
from .segments import IdentificationError, Level


@dataclass(frozen=True)
class RelaxationWindow:
    """The relaxation samples the fit uses and the rested instant."""

    r_fit: NDArray[np.int64]  # log-spaced samples of the relaxation
    relax_len_s: float
    n0: int  # the rested instant before the first pulse
    t_origin: float
    m0: int  # first sample of the scan
    tau2_max_s: float


def relaxation_window(t: NDArray, level: Level, s: FitSettings) -> RelaxationWindow:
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
    return RelaxationWindow(r_fit, relax_len, n0, float(t_origin), int(m0), tau2_max)


def edge_r0(log: LogArrays, level: Level) -> list[PulseFit]:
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


def slow_history(
    log: LogArrays,
    level: Level,
    w: RelaxationWindow,
    slow_profile: tuple[NDArray, float, float] | None,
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


def scan_problem(
    log: LogArrays,
    level: Level,
    w: RelaxationWindow,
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


def parameters(
    log: LogArrays,
    level: Level,
    w: RelaxationWindow,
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
    assert best is not None  # three starts were tried
    ocv0, a1, a2, tau1, rho = best.x
    return np.array([ocv0, a1, a2, tau1, min(tau1 * rho, tau2_max)])
