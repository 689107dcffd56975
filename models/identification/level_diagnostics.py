"""Judging one level's fit: values per pulse, R^2 and RMSE, failures (problems) and active
constraints that are not failures (notes), from the solver's solution (see `level_fit`).
"""

from __future__ import annotations

import math

import numpy as np

from .level_model import SLOPE_DEFAULTS, LevelProblem, slow_tau
from .level_setup import RelaxationWindow
from .level_types import (
    VANISHED_R2_FRACTION,
    FitSettings,
    HeldSlowBranch,
    LevelFit,
    LogArrays,
    PulseFit,
)
from .param_vector import ParameterVector
from .segments import Level


def diagnose(
    log: LogArrays,
    level: Level,
    w: RelaxationWindow,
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


def _at_bound(x: float, lo: float, hi: float) -> bool:
    return bool(x <= lo * (1 + 1e-3) + 1e-12 or x >= hi * (1 - 1e-3))
