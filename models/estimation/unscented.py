"""Unscented-transform pieces of the filter, built on filterpy's.

filterpy's `UnscentedKalmanFilter` calls the process model once per sigma point in a
Python loop (~240 us a tick of its own here); the estimator instead steps all sigma points
through one vectorised `Tecm.step_many` and uses filterpy's `MerweScaledSigmaPoints`
weights around it (the mean and covariance as filterpy's `unscented_transform` computes
them: `process.central_transform`, tested against it). This module holds what sits
between them: the sigma points drawn without a Python loop, the cross covariance, the
scalar Kalman updates the measurements need, and the guard that keeps P symmetric
positive definite.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints
from numpy.typing import NDArray
from scipy.linalg.lapack import dpotrf

__all__ = ["SigmaPoints", "ensure_spd", "scalar_update"]


class SigmaPoints:
    """Merwe scaled sigma points of an n-state (filterpy's weights and ordering)."""

    def __init__(self, n: int, alpha: float, beta: float, kappa: float):
        self._merwe = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa)
        self.n = n
        self.wm: NDArray[np.float64] = self._merwe.Wm
        self.wc: NDArray[np.float64] = self._merwe.Wc
        self._gamma2 = alpha * alpha * (n + kappa)  # lambda + n
        self._buf = np.empty((2 * n + 1, n))

    def draw(self, x: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        """(2n+1, n) sigma points, rows x, x + U_k, x - U_k with U^T U = (lambda + n) P.

        The same points as filterpy's `MerweScaledSigmaPoints.sigma_points` (tested),
        without its per-state loop; raises numpy.linalg.LinAlgError if P is not SPD.
        """
        # LAPACK's Cholesky directly: numpy.linalg.cholesky's checks and wrapping cost three
        # times the factorisation of an 11 x 11 matrix
        u, info = dpotrf(self._gamma2 * p, lower=0, clean=1)  # upper factor: rows are offsets
        if info != 0:
            raise np.linalg.LinAlgError(f"P is not positive definite (LAPACK potrf info {info})")
        s = self._buf
        n = self.n
        s[0] = x
        np.add(x, u, out=s[1 : n + 1])
        np.subtract(x, u, out=s[n + 1 :])
        return s.copy()

    def filterpy_points(self, x: NDArray[np.float64], p: NDArray[np.float64]):
        """filterpy's own sigma points (tests compare `draw` with these)."""
        return self._merwe.sigma_points(x, p)


def cross_covariance(wc, dx: NDArray[np.float64], dz: NDArray[np.float64]) -> NDArray[np.float64]:
    """P_xz of a scalar measurement: sum_i Wc_i dx_i dz_i, dx (2n+1, n), dz (2n+1,)."""
    return (wc * dz) @ dx


def scalar_update(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    pxz: NDArray[np.float64],
    s: float,
    innovation: float,
    frozen: NDArray[np.bool_] | None = None,
) -> None:
    """Kalman update for one scalar measurement, in place: K = P_xz / S, x += K nu,
    P -= K K^T S (the same for a linear H, where P_xz = P H^T, and for the unscented case).

    `frozen` states are not corrected by this measurement (a Schmidt, "consider", update:
    their gain is zero, and P takes the Joseph form of that suboptimal gain,
    P - K P_xz^T - P_xz K^T + K S K^T, so it stays an honest covariance).
    """
    k = pxz / s
    kc = k[:, None]  # outer products by broadcasting: np.outer's own, without its wrapper
    if frozen is None:
        x += k * innovation
        p -= kc * pxz
        return
    k[frozen] = 0.0
    x += k * innovation
    kp = kc * pxz
    p -= kp
    p -= kp.T
    p += s * (kc * k)


def ensure_spd(p: NDArray[np.float64], floor: NDArray[np.float64]) -> bool:
    """Make P symmetric and positive definite in place; True if it needed more than that.

    Symmetrised always. If a variance is below its floor or the correlation matrix is not
    positive definite, the variances are lifted to their floors and the correlation
    matrix's eigenvalues to 1e-9: a repair (counted by the caller), not the normal path.
    The repair works on the correlation matrix because the variances span 1e-20 (a
    vanishing RC branch) to 1 (a factor's logarithm): lifting P's own eigenvalues to a
    floor that small leaves it as unfactorable as before.
    """
    p += p.T
    p *= 0.5
    diag = np.diagonal(p)
    if not np.all(np.isfinite(p)):
        return True  # the caller re-initialises; nothing to repair
    if np.all(diag >= floor):
        d = np.sqrt(diag)
        try:
            np.linalg.cholesky(p / np.outer(d, d))
            return False
        except np.linalg.LinAlgError:
            pass
    d = np.sqrt(np.maximum(diag, floor))
    c = p / np.outer(d, d)
    w, v = np.linalg.eigh(0.5 * (c + c.T))
    c = (v * np.maximum(w, 1e-9)) @ v.T
    p[:] = c * np.outer(d, d)
    p += p.T
    p *= 0.5
    return True
