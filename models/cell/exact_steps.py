"""Exact discretisations the TECM and the identification share: one source for each formula.

- An RC branch dU/dt = -U/tau + I/C driven by a current linear over the step (first-order
  hold; zero-order hold is i0 = i1) has the closed form U(t) = A e^{-t/tau} + B + K t with
  K = R (i1 - i0)/dt, B = R i0 - K tau, A = u0 - B.
- The lumped thermal mass with cooling hA towards T_amb and a constant heat rate Q over
  the step: T1 = T_amb + (T0 - T_amb) e^{-x} + Q dt / (m c) g, x = hA dt / (m c),
  g = (1 - e^{-x}) / x.
- A chain of such affine steps x[n+1] = a[n] x[n] + b[n] is solved for all n at once by a
  parallel prefix scan, which is how whole profiles run vectorised.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

SMALL_COOLING_X = 1e-8  # below this hA dt / (m c), the series form of the thermal factors


def rc_step(u0, i0, i1, r, c, dt, exp=math.exp, expm1=math.expm1):
    """One RC branch over dt for a current linear from i0 to i1.

    Returns (U at the end, integral of U^2 over the step). Python floats by default (the
    1 Hz loop); `Tecm.step_many` passes numpy's exp/expm1 so arrays (e.g. an unscented
    filter's sigma points) go through the same formulas, element by element.
    """
    tau = r * c
    a = dt / tau
    e = exp(-a)
    e1 = -expm1(-a)  # 1 - e^{-a}
    k = r * (i1 - i0) / dt
    b = r * i0 - k * tau
    aa = u0 - b
    u1 = u0 * e + r * i0 * e1 + r * (i1 - i0) * (1.0 - e1 / a)
    # integral over [0, dt] of (A e^{-t/tau} + B + K t)^2
    int_e2 = -0.5 * tau * expm1(-2.0 * a)
    int_e = tau * e1
    int_te = tau * tau * (e1 - a * e)
    sq = (
        aa * aa * int_e2
        + 2.0 * aa * b * int_e
        + 2.0 * aa * k * int_te
        + b * b * dt
        + b * k * dt * dt
        + k * k * dt * dt * dt / 3.0
    )
    return u1, sq


def rc_step_scaled(u0, i0, i1, r, c, dt, scale):
    """`rc_step` for a branch of resistance scale*r and capacitance c/scale (time constant
    r c whatever the scale), for arrays of start voltages and scales.

    U(t) = u0 phi(t) + scale psi(t), phi the free decay of 1 V and psi the forced response
    of (r, c), so U at the end is linear and the integral of U^2 quadratic in (u0, scale):
    their coefficients are `rc_step`'s formulas for the free decay and the forced response,
    computed once for all elements (with one exp; tested against `rc_step`).
    """
    tau = r * c
    a = dt / tau
    decay = math.exp(-a)
    e1 = -math.expm1(-a)  # 1 - e^{-a}
    k = r * (i1 - i0) / dt
    b = r * i0 - k * tau  # psi(t) = -b e^{-t/tau} + b + k t
    u_forced = r * i0 * e1 + r * (i1 - i0) * (1.0 - e1 / a)
    sq_free = -0.5 * tau * math.expm1(-2.0 * a)  # integral of phi^2
    int_e = tau * e1
    int_te = tau * tau * (e1 - a * decay)
    phi_psi = -b * sq_free + b * int_e + k * int_te
    sq_forced = (
        b * b * sq_free
        - 2.0 * b * b * int_e
        - 2.0 * b * k * int_te
        + b * b * dt
        + b * k * dt * dt
        + k * k * dt * dt * dt / 3.0
    )
    return (
        u0 * decay + scale * u_forced,
        u0 * (u0 * sq_free + scale * (2.0 * phi_psi)) + scale * scale * sq_forced,
    )


def rc_heat_many(u0, i0, i1, r, c, dt):
    """Integral of U^2 over each step, vectorised (the formula of `rc_step`)."""
    tau = r * c
    a = dt / tau
    e = np.exp(-a)
    e1 = -np.expm1(-a)
    k = r * (i1 - i0) / dt
    b = r * i0 - k * tau
    aa = u0 - b
    return (
        aa * aa * (-0.5 * tau * np.expm1(-2.0 * a))
        + 2.0 * aa * b * (tau * e1)
        + 2.0 * aa * k * (tau * tau * (e1 - a * e))
        + b * b * dt
        + b * k * dt * dt
        + k * k * dt * dt * dt / 3.0
    )


def rc_scan(u0: float, i0, i1, r, tau, dt) -> NDArray[np.float64]:
    """RC branch voltage at every sample of a profile (index 0 is u0), vectorised.

    Per step U[n+1] = e U[n] + forced, the end value of `rc_step`.
    """
    a = dt / tau
    e = np.exp(-a)
    e1 = -np.expm1(-a)
    forced = r * i0 * e1 + r * (i1 - i0) * (1.0 - e1 / a)
    return affine_scan(e, forced, u0)


def thermal_step_factors(x: float) -> tuple[float, float]:
    """(e^{-x}, g) of the exact lumped-thermal step for x = hA dt / (m c) (scalar).

    g = (1 - e^{-x}) / x, evaluated stably for small x (g -> 1: no cooling, pure heating).
    """
    if x < SMALL_COOLING_X:
        return 1.0 - x, 1.0 - 0.5 * x
    return math.exp(-x), -math.expm1(-x) / x


def thermal_step_factors_many(x: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Vectorised `thermal_step_factors` (the same branches, element by element)."""
    small = x < SMALL_COOLING_X
    if not small.any():  # the usual case; np.where costs as much as the formulas
        return np.exp(-x), -np.expm1(-x) / x
    decay = np.where(small, 1.0 - x, np.exp(-x))
    gain = np.where(small, 1.0 - 0.5 * x, -np.expm1(-x) / np.where(small, 1.0, x))
    return decay, gain


def affine_scan(a: NDArray[np.float64], b: NDArray[np.float64], x0: float) -> NDArray[np.float64]:
    """x[0] = x0, x[n+1] = a[n] x[n] + b[n], for all n at once (parallel prefix, log2 N passes).

    Numerically as benign as the sequential loop: only products of the a's and sums occur.
    """
    aa = np.asarray(a, dtype=float).copy()
    bb = np.asarray(b, dtype=float).copy()
    shift = 1
    n = len(aa)
    while shift < n:
        # compose each map with the one `shift` earlier: x -> a_i (a_j x + b_j) + b_i
        bb[shift:] = aa[shift:] * bb[:-shift] + bb[shift:]
        aa[shift:] = aa[shift:] * aa[:-shift]
        shift *= 2
    out = np.empty(n + 1)
    out[0] = x0
    out[1:] = aa * x0 + bb
    return out
