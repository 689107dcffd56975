"""One SOC level's fit problem: the samples the TECM's exact 2-RC equations run through and
the terminal voltage they give for a parameter set (the model behind `level_fit`).

The scan covers the level's relaxation (log-spaced samples, the runs of unfitted ones
between them merged into exact decay steps: `MergedRests`) and every sample from the
rested instant on, with the current linear over each step (as `Tecm`). Within the level,
OCV = OCV0 + k- (s - s0)- + k+ (s - s0)+ + theta (T - T0) (plus q- (s - s0)-^2 + q+ (s -
s0)+^2 where the pulses move SOC further than `level_types.CURVATURE_SOC` from s0: a 30 s
4C pulse moves it by 3 %, over which LFP's OCV bends), and the parameters follow
common relative slopes in SOC (gamma for R0/R1, beta1/beta2 for the time constants) and
temperature (alpha0 for R0, alpha for the fast branch, alpha2 for the slow one), measured
from each pulse's own SOC and temperature. With a `SlowHistory`, the slow branch's voltage
entering the relaxation is simulated from rest through the level above's pulses and the
SOC step instead of being a free amplitude.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..cell.exact_steps import rc_scan

# A relative slope's factor (1 + slope * x) is held above this: a trial point of the
# solver with a steep slope over a wide range (30 s 4C pulses move SOC by 3 %) would
# otherwise give a time constant of zero or below and the scan's exponentials overflow.
FACTOR_FLOOR = 1e-3

U2_CACHE_SIZE = 64  # history results kept per problem (`LevelProblem._u2_entering`)

# Level parameters a problem may leave out, and their value when it does.
SLOPE_DEFAULTS: Mapping[str, float] = dict.fromkeys(
    ("k_below", "k_above", "q_below", "q_above", "beta1", "beta2", "gamma", "theta", "alpha",
     "alpha2", "alpha0"), 0.0,
)  # fmt: skip


@dataclass(frozen=True)
class SlowHistory:
    """The steps from where the slow branch was last at rest to the relaxation's start.

    Per step a weight w mixes the level above's R2 and tau2 into this level's:
    value = (1 - w) * this level's + w * the level above's (`history_profile`).
    """

    i0: NDArray[np.float64]
    i1: NDArray[np.float64]
    dt: NDArray[np.float64]
    d_temp: NDArray[np.float64]  # cell temperature relative to the rested instant
    weight: NDArray[np.float64] | float
    r2_above_ohm: float
    tau2_above_s: float


@dataclass(frozen=True)
class MergedRests:
    """Runs of rest steps whose inner samples are not fitted, each run one scan step.

    In a rest both branches carry no current (R1 = R2 = 0 there), so over a run U decays
    by exactly exp(-sum of dt / tau) with tau at each fine step's SOC and temperature; the
    fine steps' own values are kept so that sum is the one the 1 Hz scan would multiply
    out (a long relaxation at 1 Hz is thousands of steps, of which ~80 are fitted).
    """

    steps: NDArray[np.int64]  # the scan steps that stand for a run
    starts: NDArray[np.int64]  # where each run begins in the arrays below (`np.add.reduceat`)
    dt: NDArray[np.float64]  # the runs' fine steps, run after run
    s_step: NDArray[np.float64]
    temp_step: NDArray[np.float64]


@dataclass(frozen=True)
class LevelProblem:
    """Arrays over the scan's samples idx (steps n -> n+1); see the module docstring."""

    idx: NDArray[np.int64]
    keep: NDArray[np.bool_]  # residual samples idx[1:] that count
    i_idx: NDArray[np.float64]  # current at each sample
    i0: NDArray[np.float64]  # current at each step's start
    i1: NDArray[np.float64]  # and end
    dt: NDArray[np.float64]
    rest: NDArray[np.bool_]  # step outside every pulse
    pulse_of_step: NDArray[np.int64]  # pulse of each step (0 in rests)
    s_idx: NDArray[np.float64]  # SOC relative to the rested SOC, per sample
    s_step: NDArray[np.float64]  # per step
    temp_idx: NDArray[np.float64]  # temperature relative to the rested instant, per sample
    temp_step: NDArray[np.float64]  # per step
    s_mid_step: NDArray[np.float64]  # SOC of the step's pulse (its mean)
    t_mid_step: NDArray[np.float64]  # temperature of the step's pulse
    r0_samples: NDArray[np.float64]  # each pulse's edge R0 over its samples, 0 elsewhere
    s_r0: NDArray[np.float64]  # SOC at which the TECM evaluates each sample's R0
    t_r0: NDArray[np.float64]
    s_end_samples: NDArray[np.float64]  # SOC and temperature where each edge R0 was seen
    t_end_samples: NDArray[np.float64]
    n_pulses: int
    history: SlowHistory | None
    merged: MergedRests | None = None
    _u2_cache: dict[tuple[float, float, float], float] = field(
        default_factory=dict, compare=False, repr=False
    )

    def position(self, row: int) -> int:
        """Where log row `row` (one the scan holds) sits in the scan."""
        return int(np.searchsorted(self.idx, row))

    def pulse_rows(self, x: NDArray[np.float64], first: int) -> NDArray[np.float64]:
        """(R1, tau1) of each pulse, shape (n_pulses, 2), from the solver's vector whose
        entry `first` is the first pulse's R1 (then its tau1, the next pulse's R1, ...)."""
        return x[first:].reshape(self.n_pulses, 2)

    def simulate(
        self, d: Mapping[str, float], pp: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Terminal voltage, U1 and U2 at every sample for level parameters `d` and the
        pulses' (R1, tau1) rows `pp`."""
        km, kp = d["k_below"], d["k_above"]
        th, al = d["theta"], d["alpha"]
        sr = self.s_idx
        below, above = np.minimum(sr, 0.0), np.maximum(sr, 0.0)
        ocv = d["ocv0"] + km * below + kp * above + th * self.temp_idx
        if d["q_below"] or d["q_above"]:  # curvature, for pulses that move SOC far
            ocv = ocv + d["q_below"] * below**2 + d["q_above"] * above**2
        c, s_step = self.pulse_of_step, self.s_step
        t1r = d["tau1r"]
        ft = _factor(al, self.temp_step)  # temperature factor of each step
        ft_mid = _factor(al, self.t_mid_step)
        tau1 = ft * np.where(
            self.rest,
            t1r * _factor(d["beta1"], s_step),
            pp[c, 1] * _linear(d["beta1"], s_step, self.s_mid_step) / ft_mid,
        )
        r1 = np.where(
            self.rest,
            0.0,
            pp[c, 0] * _linear(d["gamma"], s_step, self.s_mid_step) * ft / ft_mid,
        )
        tau2 = slow_tau(d, s_step, self.temp_step)
        r2 = np.where(self.rest, 0.0, tau2 / d["c2"])
        m = self.merged
        if m is not None:  # a merged run decays by the sum of its fine steps' dt / tau
            rest1 = _factor(al, m.temp_step) * (t1r * _factor(d["beta1"], m.s_step))
            rest2 = slow_tau(d, m.s_step, m.temp_step)
            dt_run = self.dt[m.steps]
            tau1[m.steps] = dt_run / np.add.reduceat(m.dt / rest1, m.starts)
            tau2[m.steps] = dt_run / np.add.reduceat(m.dt / rest2, m.starts)
        u1 = rc_scan(d["u10"], self.i0, self.i1, r1, tau1, self.dt)
        u2 = rc_scan(self._u2_entering(d), self.i0, self.i1, r2, tau2, self.dt)
        # the TECM evaluates R0 at the SOC of the step's start
        r0 = (
            self.r0_samples
            * _linear(d["gamma"], self.s_r0, self.s_end_samples)
            * _linear(d["alpha0"], self.t_r0, self.t_end_samples)
        )
        return ocv - self.i_idx * r0 - u1 - u2, u1, u2

    def _u2_entering(self, d: Mapping[str, float]) -> float:
        """U2 at the scan's start: free (`u20`), or charged from rest by the history.

        The history's scan (the level above's pulses and the SOC step, ~1000 steps at 1 Hz)
        depends on three parameters only, so it is kept for their last values: of a
        Jacobian's ~30 finite-difference columns, three move them.
        """
        h = self.history
        if h is None:
            return d["u20"]
        t2r, c2, alpha2 = float(d["tau2r"]), float(d["c2"]), float(d["alpha2"])
        key = (t2r, c2, alpha2)
        cache = self._u2_cache
        if key not in cache:
            l_ft = _factor(alpha2, h.d_temp)
            r2_h = ((1.0 - h.weight) * (t2r / c2) + h.weight * h.r2_above_ohm) * l_ft
            tau2_h = ((1.0 - h.weight) * t2r + h.weight * h.tau2_above_s) * l_ft
            if len(cache) >= U2_CACHE_SIZE:
                cache.clear()
            cache[key] = float(rc_scan(0.0, h.i0, h.i1, r2_h, tau2_h, h.dt)[-1])
        return cache[key]


def slow_tau(d: Mapping[str, float], s, temp):
    """The slow branch's time constant at SOC `s` and temperature `temp` (both relative to
    the rested instant): tau2 of the rest times its SOC and temperature factors."""
    return d["tau2r"] * _factor(d["beta2"], s) * _factor(d["alpha2"], temp)


def _factor(slope: float, x):
    """1 + slope * x, held above `FACTOR_FLOOR`."""
    return np.maximum(1.0 + slope * x, FACTOR_FLOOR)


def _linear(slope: float, s, s_ref):
    """f(s)/f(s_ref) for f = 1 + slope * s linear in SOC (s relative to the rested SOC):
    a parameter known at s_ref, following the level's common relative SOC slope."""
    return _factor(slope, s) / _factor(slope, s_ref)
