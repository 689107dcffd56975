"""HPPC pulses: segment a log by its current, then fit each SOC level's pulses and rests.

Segmentation: consecutive samples with the same current (within a tolerance) form a run;
|I| below 1 % of the largest current is a rest, an active run up to `pulse_max_s` long a
pulse, a longer one a load (the SOC step between levels). A level is the rest before a
group of pulses (the relaxation after the previous SOC step) plus those pulses, each with
the rest after it.

Fit (one `scipy.optimize.least_squares` problem per level, with bounds): the TECM's exact
2-RC discretisation (linear current over each step, as `tecm.Tecm`) runs through the
level's relaxation and pulses, so the polarisation each pulse inherits from the ones
before is modelled, not ignored (with 40 s rests and tau2 of minutes it never relaxes):

* each pulse has its own R1 and tau1 (fast branch); the slow branch has one C2 per level
  and the relaxation's tau2, so R2 = tau2 / C2 (its current dependence is not
  identifiable from this protocol). The slow branch's voltage entering the relaxation is
  not a free amplitude: it is what the current since that branch was last at rest (the
  level above's pulses and the SOC step, a 1C load of ~6 min) left in it, simulated with
  R2 and tau2 linear in SOC from the level above's to this level's. So R2 is pinned by
  the long-time response (the relaxation after minutes of load), as a drive needs it. A
  10 s pulse alone sees only the slow branch's early ramp (U2 ~ I t / C2); in a physics
  cell that ramp also holds faster diffusion, and R2 = tau2 / C2 from it alone
  overstated the slow overpotential several-fold (tenfold at some SOC of the DFN cell);
* R0 of each pulse is the mean of its two instantaneous voltage steps (start and end
  edge): the start edge sees the rested surface, the end edge the surface after 10 s of
  current (lower R0 on discharge, higher on charge in a physics cell);
* the rests share tau1_rest and tau2_rest; the relaxation before the pulses (an hour in
  the protocol) pins tau2 and the rested OCV. The bound between the branches (tau1 <
  split <= tau2) comes from a pre-fit of that relaxation (tau2 >= 3 tau1), since it
  depends on the cell; tau2 is bounded above by a third of the relaxation, so the slow
  branch cannot stand in for the OCV slope;
* within the level, OCV = OCV0 + k- (s - s0)- + k+ (s - s0)+ + theta (T - T0), and the
  parameters follow common relative slopes in SOC (gamma for R0/R1, beta1/beta2 for the
  time constants) and temperature (alpha0 for R0, alpha for the fast branch, alpha2 for
  the slow one, also over its history: the cell warms during the SOC step), measured from
  each pulse's own SOC and temperature: the SOC falls by up to 2 % over a level's pulses
  and the cell warms, and unmodelled, those drifts leak into C2.

Every pulse gets R^2 and RMSE over its pulse and following rest. A pulse that fails (bad
R^2, non-positive R0, a level that did not converge or whose tau2 hits its upper bound)
is marked with the reason; `fit_level_robust` refits its level without it (its R1, tau1
held at the level's median), and the caller fills its grid node by interpolation. Active
constraints that are not failures (a branch that vanishes or merges) are kept as notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..cell.tecm import affine_scan

REST_FRACTION = 0.01  # |I| below this fraction of the largest |I| is a rest
VANISHED_R2_FRACTION = 0.01  # R2 below this fraction of R0: the slow branch is absent


class IdentificationError(ValueError):
    """HPPC data cannot be identified; the message names the column/row where it can."""


@dataclass(frozen=True)
class Run:
    """Samples [start, stop) at one constant current."""

    kind: str  # "rest", "pulse", "load"
    start: int
    stop: int
    current_a: float
    duration_s: float


@dataclass(frozen=True)
class Level:
    """One SOC level: the rest before its pulses (if any), the load (SOC step) that rest
    relaxes from (if any), and (pulse, rest after) pairs."""

    relax: Run | None
    pulses: tuple[tuple[Run, Run], ...]
    load: Run | None = None
    history_start: int = 0  # where the slow branch was last at rest before `load`

    @property
    def start(self) -> int:
        return self.relax.start if self.relax else self.pulses[0][0].start

    def history_samples(self) -> NDArray[np.int64]:
        """Samples from the one before `history_start` to the relaxation's first: their
        steps carry the slow branch from rest into the relaxation (needs `relax`)."""
        assert self.relax is not None
        return np.arange(max(self.history_start - 1, 0), self.relax.start + 1)

    @property
    def stop(self) -> int:
        return self.pulses[-1][1].stop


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
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def ocv_near(self, soc: float) -> float:
        """The level's local OCV model at `soc` (meaningful within its pulses' SOC range)."""
        ds = soc - self.soc0
        return self.ocv0_v + self.k_below_v * min(ds, 0.0) + self.k_above_v * max(ds, 0.0)


# ---------------------------------------------------------------- segmentation


def segment_runs(
    time_s: NDArray[np.float64], current_a: NDArray[np.float64], pulse_max_s: float = 120.0
) -> list[Run]:
    """Split the log into constant-current runs and classify them."""
    i = np.asarray(current_a, dtype=float)
    t = np.asarray(time_s, dtype=float)
    i_max = float(np.max(np.abs(i))) if len(i) else 0.0
    if i_max == 0.0:
        raise IdentificationError("column current_a: no pulses (current is zero throughout)")
    tol = REST_FRACTION * i_max
    starts = [0]
    ref = i[0]
    for n in range(1, len(i)):
        if abs(i[n] - ref) > tol:
            starts.append(n)
            ref = i[n]
    bounds = [*starts, len(i)]
    runs = []
    for k in range(len(starts)):
        a, b = bounds[k], bounds[k + 1]
        end_t = t[b] if b < len(t) else t[b - 1]
        mean_i = float(np.mean(i[a:b]))
        dur = float(end_t - t[a])
        if abs(mean_i) <= tol:
            kind = "rest"
        elif dur <= pulse_max_s:
            kind = "pulse"
        else:
            kind = "load"
        runs.append(Run(kind, a, b, mean_i, dur))
    return runs


def find_levels(runs: list[Run]) -> tuple[list[Level], list[str]]:
    """Group runs into levels; pulses without a rest after them are listed as skipped."""
    levels: list[Level] = []
    skipped: list[str] = []
    relax: Run | None = None
    load: Run | None = None  # the load the current `relax` follows
    history = 0  # first sample since the slow branch was at rest (before that load)
    group: list[tuple[Run, Run]] = []
    for k, run in enumerate(runs):
        nxt = runs[k + 1] if k + 1 < len(runs) else None
        if run.kind == "pulse":
            if nxt is not None and nxt.kind == "rest":
                group.append((run, nxt))
            else:
                skipped.append(f"pulse at data row {run.start + 2} has no rest after it")
        elif run.kind == "rest":
            if group and group[-1][1] is run:
                continue
            if group:
                levels.append(Level(relax, tuple(group), load, history))
                group = []
            load = runs[k - 1] if k > 0 and runs[k - 1].kind == "load" else None
            relax = run
        else:  # load: its slow-branch history starts at the pulses before it, if any
            next_history = group[0][0].start if group else run.start
            if group:
                levels.append(Level(relax, tuple(group), load, history))
                group = []
            relax = load = None
            history = next_history
    if group:
        levels.append(Level(relax, tuple(group), load, history))
    return levels, skipped


# ---------------------------------------------------------------- level fit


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


def relaxation_is_informative(v: NDArray, level: Level, min_change_v: float = 2e-5) -> bool:
    """Whether the rest before the level's pulses shows a relaxation (pins tau2)."""
    r = level.relax
    return (
        r is not None and r.stop - r.start >= 10 and abs(v[r.stop - 1] - v[r.start]) > min_change_v
    )


def fit_level(
    t: NDArray,
    i: NDArray,
    v: NDArray,
    soc: NDArray,
    temp_c: NDArray,
    level: Level,
    settings: FitSettings,
    tau2_fixed_s: float | None = None,
    tau_split_s: float | None = None,
    c2_fixed_f: float | None = None,
    exclude: dict[int, tuple[float, float]] | None = None,
    slow_profile: tuple[NDArray, float, float] | None = None,
    tie_history: bool = True,
) -> LevelFit:
    """Fit one level (see the module docstring).

    When the rest before the pulses is flat, `tau2_fixed_s`, `c2_fixed_f` and
    `tau_split_s` (from a neighbouring level) hold the slow branch and the bound between
    the branches: the pulses' early ramp alone would set C2, see the module docstring.
    `exclude` maps pulses left out of the residual to the (R1, tau1) they are held at.
    `slow_profile`
    (`history_profile`) mixes the level above into the slow branch's history before the
    relaxation; without it that history has this level's R2 and tau2 throughout.
    `tie_history=False` leaves the slow branch's voltage entering the relaxation free (a
    relaxation that does not describe the pulses, see identify._fit_log).
    """
    exclude = exclude or {}
    s = settings
    relax = level.relax
    pulses = level.pulses
    n_p = len(pulses)
    # --- relaxation part (closed form at constant SOC), log-spaced samples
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
    soc0 = float(soc[n0])
    # --- one scan over the relaxation and the pulses: steps n -> n+1 from m0 to stop - 1
    stop = level.stop
    m0 = relax.start if relax is not None and len(r_fit) else n0
    idx = np.arange(m0, stop)
    cls = np.full(stop - m0, -1, dtype=int)  # pulse number of each sample, -1 in rests
    for j, (p, _) in enumerate(pulses):
        cls[p.start - m0 : p.stop - m0] = j
    step_cls = np.maximum(cls[1:], cls[:-1])  # a step touching a pulse belongs to it
    rest = step_cls < 0
    c = np.maximum(step_cls, 0)
    dt = np.diff(t[idx])
    i0, i1 = i[idx[:-1]], i[idx[1:]]
    keep = np.zeros(len(idx) - 1, dtype=bool)  # residual samples idx[1:]
    keep[r_fit[r_fit > m0] - m0 - 1] = True  # log-spaced samples of the relaxation
    keep[n0 - m0 :] = True  # every sample from the rested instant on
    for p, _ in pulses:
        keep[p.start - m0 - 1] = False  # first sample of a pulse: ramp step in linear hold
    for j in exclude:  # a failed pulse: its samples do not steer the others' parameters
        p, r = pulses[j]
        keep[p.start - m0 - 1 : r.stop - m0 - 1] = False
    s_rel = soc - soc0
    s_step = s_rel[idx[:-1]]  # SOC of each step, relative to the rested SOC
    moves = bool(np.any(np.abs(s_rel[idx]) > 1e-6))
    d_temp = temp_c - temp_c[n0]  # temperature relative to the rested instant
    dt_step = d_temp[idx[:-1]]
    warms = bool(np.any(np.abs(d_temp[np.concatenate([r_fit, idx])]) > 1e-3))
    # --- R0 from the two instantaneous steps of each pulse. The start edge sees the
    # rested surface, the end edge the surface after the pulse's current (lower R0 on
    # discharge, higher on charge in a physics cell); a drive's current changes every few
    # seconds, so the R0 it sees lies between: the mean of the two edges. Each step's R0
    # is taken at the SOC and temperature of the step's start, as the TECM does.
    fits: list[PulseFit] = []
    for p, _ in pulses:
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
    r0_samples = np.zeros(len(idx))
    s_end_samples = np.zeros(len(idx))
    t_end_samples = np.zeros(len(idx))
    for j, (p, _) in enumerate(pulses):
        r0_samples[p.start - m0 : p.stop - m0] = fits[j].r0_ohm
        s_end_samples[p.start - m0 : p.stop - m0] = fits[j].soc_r0 - soc0
        t_end_samples[p.start - m0 : p.stop - m0] = fits[j].temp_r0_c - temp_c[n0]
    s_mid = np.array([f.soc - soc0 for f in fits])
    t_mid = np.array([f.temp_c - temp_c[n0] for f in fits])

    # --- parameters: named level parameters, then (R1, tau1) per pulse
    tr = t[r_fit] - t_origin
    g = _relax_guess(tr, v[r_fit], s, tau2_max) if len(r_fit) and tau2_fixed_s is None else None
    if tau_split_s is not None:
        split = tau_split_s
    elif g is not None:
        split = math.sqrt(g[3] * g[4])  # between the two time constants of the relaxation
    else:
        split = s.default_split_s
    names = ["ocv0", "u10", "u20", "tau1r", "tau2r", "c2"]
    x0 = [float(v[n0]), 0.0, 0.0, 0.3 * split, min(3.0 * split, tau2_max), 3e5]
    lo = [0.0, -1.0, -1.0, s.tau1_min_s, split, 1e2]
    hi = [10.0, 1.0, 1.0, split, tau2_max, 1e9]
    if g is not None:
        x0[:5] = [float(a) for a in g]
    if tau2_fixed_s is not None:  # flat rest: the short rests alone cannot pin tau2
        x0[4], lo[4], hi[4] = tau2_fixed_s, tau2_fixed_s, tau2_fixed_s * (1.0 + 1e-9)
    load = level.load
    if not tie_history or load is None or load.start == 0 or relax is None or m0 != relax.start:
        load = None
    if load is not None:
        # U2 entering the relaxation is what the current since the slow branch was last at
        # rest (the previous level's pulses and the SOC step) left in it, not a free
        # amplitude: otherwise only the pulses' early ramp sets C2, and R2 = tau2 / C2
        # extrapolates a slow overpotential that the relaxation after the step lacks
        for seq in (names, x0, lo, hi):
            del seq[2]
        l_idx = level.history_samples()
        l_i0, l_i1, l_dt = i[l_idx[:-1]], i[l_idx[1:]], np.diff(t[l_idx])
        l_w, l_r2, l_tau2 = slow_profile if slow_profile is not None else (0.0, 0.0, 0.0)
        l_dtemp = d_temp[l_idx[:-1]]  # the cell warms over the SOC step
        warms = warms or bool(np.any(np.abs(l_dtemp) > 1e-3))
    k_tau2, k_c2 = names.index("tau2r"), names.index("c2")
    if c2_fixed_f is not None:
        x0[k_c2], lo[k_c2], hi[k_c2] = c2_fixed_f, c2_fixed_f, c2_fixed_f * (1.0 + 1e-9)
    has_below = bool(np.any(s_rel[idx] < -1e-6))
    has_above = bool(np.any(s_rel[idx] > 1e-6))
    # OCV slopes below/above s0 (V per unit SOC); relative SOC slopes of the rest time
    # constants (beta1, beta2) and of the resistances within a pulse (gamma)
    for present, name, limit in (
        (has_below, "k_below", 100.0),
        (has_above, "k_above", 100.0),
        (moves, "beta1", 50.0),
        (moves, "beta2", 50.0),
        (moves, "gamma", 50.0),
        (warms, "theta", 0.1),  # OCV temperature coefficient (V/K)
        (warms, "alpha", 0.5),  # relative temperature slope of R1 and tau1 (1/K)
        (warms, "alpha2", 0.5),  # of R2 and tau2 (1/K): its own, diffusion is not kinetics
        (warms, "alpha0", 0.5),  # relative temperature slope of R0 (1/K)
    ):
        if present:
            names.append(name)
            x0.append(0.0)
            lo.append(-limit)
            hi.append(limit)
    n_fixed = len(x0)
    for j, (p, _) in enumerate(pulses):
        r_pol = max((v[p.start - 1] - v[p.stop - 1]) / p.current_a - fits[j].r0_ohm, 1e-5)
        tau1 = 0.3 * split
        if j in exclude:
            r1_held, tau1_held = exclude[j]
            tau1_held = min(max(tau1_held, s.tau1_min_s), split)
            x0 += [r1_held, tau1_held]
            lo += [r1_held, tau1_held]
            hi += [r1_held * (1 + 1e-9), tau1_held * (1 + 1e-9)]
            continue
        x0 += [r_pol / (1.0 - math.exp(-p.duration_s / tau1)), tau1]
        lo += [1e-7, s.tau1_min_s]
        hi += [s.r_max_ohm, split]
    lo_a, hi_a = np.array(lo), np.array(hi)
    margin = 1e-9 * (hi_a - lo_a)
    x0a = np.clip(np.array(x0), lo_a + margin, hi_a - margin)

    def unpack(x):
        d = dict.fromkeys(
            ("k_below", "k_above", "beta1", "beta2", "gamma", "theta", "alpha", "alpha2", "alpha0"),
            0.0,
        )
        d.update(zip(names, x[:n_fixed], strict=True))
        return d, x[n_fixed:].reshape(n_p, 2)

    def simulate(x):
        d, pp = unpack(x)
        km, kp = d["k_below"], d["k_above"]
        th, al = d["theta"], d["alpha"]

        def ocv(n):
            sr = s_rel[n]
            return d["ocv0"] + km * np.minimum(sr, 0.0) + kp * np.maximum(sr, 0.0) + th * d_temp[n]

        t1r, t2r = d["tau1r"], d["tau2r"]
        ft = 1.0 + al * dt_step  # temperature factor of each step
        tau1 = ft * np.where(
            rest,
            t1r * (1.0 + d["beta1"] * s_step),
            pp[c, 1] * _linear(d["beta1"], s_step, s_mid[c]) / (1.0 + al * t_mid[c]),
        )
        r1 = np.where(
            rest, 0.0, pp[c, 0] * _linear(d["gamma"], s_step, s_mid[c]) * ft / (1.0 + al * t_mid[c])
        )
        tau2 = t2r * (1.0 + d["beta2"] * s_step) * (1.0 + d["alpha2"] * dt_step)
        r2 = np.where(rest, 0.0, tau2 / d["c2"])
        u1 = rc_scan(d["u10"], i0, i1, r1, tau1, dt)
        if load is None:
            u20 = d["u20"]
        else:  # the slow branch charged by the SOC step, from rest
            l_ft = 1.0 + d["alpha2"] * l_dtemp
            r2_h = ((1.0 - l_w) * (t2r / d["c2"]) + l_w * l_r2) * l_ft
            tau2_h = ((1.0 - l_w) * t2r + l_w * l_tau2) * l_ft
            u20 = rc_scan(0.0, l_i0, l_i1, r2_h, tau2_h, l_dt)[-1]
        u2 = rc_scan(u20, i0, i1, r2, tau2, dt)
        # the TECM evaluates R0 at the SOC of the step's start
        s_r0 = np.concatenate([s_rel[idx[:1]], s_step])
        t_r0 = np.concatenate([d_temp[idx[:1]], dt_step])
        r0 = (
            r0_samples
            * _linear(d["gamma"], s_r0, s_end_samples)
            * _linear(d["alpha0"], t_r0, t_end_samples)
        )
        v_scan = ocv(idx) - i[idx] * r0 - u1 - u2
        return v_scan, u1, u2

    def residual(x):
        return (simulate(x)[0][1:] - v[idx[1:]])[keep]

    sol = least_squares(
        residual, x0a, bounds=(lo_a, hi_a), x_scale="jac", ftol=1e-12,
        xtol=1e-12, gtol=1e-12, max_nfev=50 * len(x0a),
    )  # fmt: skip
    d, pp = unpack(sol.x)
    v_scan, u1, u2 = simulate(sol.x)
    level_fit = LevelFit(
        soc0=soc0,
        temp_c=float(temp_c[n0]),
        ocv0_v=float(d["ocv0"]),
        tau1_rest_s=float(d["tau1r"]),
        tau2_rest_s=float(d["tau2r"]),
        r2_rest_ohm=float(d["tau2r"] / d["c2"]),
        tau_split_s=float(split),
        u_end_v=(float(u1[-1]), float(u2[-1])),
        end_index=stop - 1,
        rmse_v=float(np.sqrt(np.mean(sol.fun**2))),
        pulses=fits,
        k_below_v=float(d["k_below"]),
        k_above_v=float(d["k_above"]),
    )
    if sol.status <= 0:
        level_fit.problems.append(f"least squares did not converge ({sol.message})")
    if tau2_fixed_s is None and d["tau2r"] >= hi_a[k_tau2] * (1 - 1e-3):
        level_fit.problems.append(
            f"tau2 at its upper bound ({d['tau2r']:.1f} s): the slow branch stands in for the "
            "OCV slope"
        )
    elif tau2_fixed_s is None and d["tau2r"] <= lo_a[k_tau2] * (1 + 1e-3):
        level_fit.notes.append(
            f"tau2 at the branch split ({d['tau2r']:.1f} s): the two time constants merge"
        )
    r2_rest = d["tau2r"] / d["c2"]
    r0_level = float(np.mean([f.r0_ohm for f in fits]))
    vanished = c2_fixed_f is None and r2_rest < VANISHED_R2_FRACTION * r0_level
    if vanished:
        level_fit.notes.append(
            f"R2 {r2_rest * 1e6:.3g} uOhm is below {VANISHED_R2_FRACTION:.0%} of R0: the slow "
            "branch vanishes here, its C2 is meaningless"
        )
    elif c2_fixed_f is None and d["c2"] <= lo_a[k_c2] * (1 + 1e-3):
        level_fit.problems.append(f"C2 at its lower bound ({d['c2']:.4g} F)")
    err = v_scan - v[idx]
    for j, (p, r) in enumerate(pulses):
        f = fits[j]
        r1, tau1 = pp[j]
        tau2 = d["tau2r"] * (1.0 + d["beta2"] * s_mid[j]) * (1.0 + d["alpha2"] * t_mid[j])
        f.r1_ohm, f.tau1_s, f.c1_f = float(r1), float(tau1), float(tau1 / r1)
        f.c2_f, f.tau2_s, f.r2_ohm = float(d["c2"]), float(tau2), float(tau2 / d["c2"])
        f.slow_branch_vanished = vanished
        a, b = p.start - m0 + 1, r.stop - m0  # the pulse (after its first sample) and its rest
        e = err[a:b]
        vv = v[idx[a:b]]
        f.rmse_v = float(np.sqrt(np.mean(e**2)))
        ss_tot = float(np.sum((vv - vv.mean()) ** 2))
        f.r_squared = 1.0 - float(np.sum(e**2)) / ss_tot if ss_tot > 0 else math.nan
        f.problems.extend(level_fit.problems)
        f.notes.extend(level_fit.notes)
        for name, val, k in (("R1", r1, 0), ("tau1", tau1, 1)):
            col = n_fixed + 2 * j + k
            if j not in exclude and _at_bound(
                val, lo_a[col], hi_a[col]
            ):  # a branch vanishes or merges: valid
                f.notes.append(f"{name} at its bound ({val:.4g})")
        if not f.r0_ohm > 0:
            f.problems.append(f"R0 from the voltage step is not positive ({f.r0_ohm:.4g} ohm)")
        if not f.r_squared >= s.min_r_squared:
            f.problems.append(f"R^2 {f.r_squared:.5f} below {s.min_r_squared}")
        if j in exclude:
            f.problems.append("left out of the level fit after failing in the first pass")
    return level_fit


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


def fit_level_robust(*args, **kwargs) -> LevelFit:
    """`fit_level`, then again without the pulses that failed on their own (bad R^2 or R0;
    if every pulse looks bad, those with an RMSE over 3x the median), so one corrupt pulse
    does not distort the parameters of the other pulses of its level."""
    fit = fit_level(*args, **kwargs)
    bad = frozenset(j for j, f in enumerate(fit.pulses) if f.problems)
    if len(bad) == len(fit.pulses):
        rmse = np.array([f.rmse_v for f in fit.pulses])
        bad = frozenset(np.nonzero(rmse > 3.0 * np.median(rmse))[0].tolist())
    if not bad or len(bad) == len(fit.pulses):
        return fit
    good = [f for j, f in enumerate(fit.pulses) if j not in bad]
    held = (float(np.median([f.r1_ohm for f in good])), float(np.median([f.tau1_s for f in good])))
    return fit_level(*args, **kwargs, exclude=dict.fromkeys(bad, held))


def _linear(slope: float, s, s_ref):
    """f(s)/f(s_ref) for f = 1 + slope * s linear in SOC (s relative to the rested SOC):
    a parameter known at s_ref, following the level's common relative SOC slope."""
    return (1.0 + slope * s) / (1.0 + slope * s_ref)


def _at_bound(x: float, lo: float, hi: float) -> bool:
    return bool(x <= lo * (1 + 1e-3) + 1e-12 or x >= hi * (1 - 1e-3))


def rc_scan(u0: float, i0, i1, r, tau, dt) -> NDArray[np.float64]:
    """RC voltage at every sample for linear current over each step (the TECM's formula)."""
    a = dt / tau
    e = np.exp(-a)
    e1 = -np.expm1(-a)
    forced = r * i0 * e1 + r * (i1 - i0) * (1.0 - e1 / a)
    return affine_scan(e, forced, u0)
