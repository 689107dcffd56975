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

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .level_diagnostics import diagnose
from .level_model import SLOPE_DEFAULTS
from .level_setup import edge_r0, parameters, relaxation_window, scan_problem, slow_history
from .level_types import FitSettings, HeldSlowBranch, LevelFit, LogArrays
from .segments import Level

# a level fit converges within ~3 evaluations per parameter (at most 88 for 29 parameters
# on packtherm's protocol); one that has not after 15 will not, and took half a minute
MAX_NFEV_PER_PARAMETER = 15
STALL_AFTER_ITERATIONS = 150  # beyond what a converging level fit needs (<= ~100 measured),
STALL_ITERATIONS = 20  # a fit whose cost fell by less than STALL_REL_COST over this many
STALL_REL_COST = 1e-3  # iterations ends there, still reported as not converged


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
    window = relaxation_window(log.t, level, settings)
    fits = edge_r0(log, level)
    history = slow_history(log, level, window, slow_profile) if tie_history else None
    problem = scan_problem(log, level, window, fits, history, exclude)
    vector, split = parameters(log, level, window, problem, fits, settings, held, exclude)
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
    return diagnose(log, level, window, problem, vector, split, fits, sol, settings, held, exclude)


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
