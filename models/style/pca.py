"""PCA of standardised variables with the usual adequacy checks (paper Tables 8-10).

All results come from the Pearson correlation matrix R (p x p) of the data X (n x p):

- PCA (Jolliffe, *Principal Component Analysis*, 2nd ed. 2002, ch. 2-3): eigenvalues
  lambda_1 >= ... >= lambda_p of R; % of variance = 100 lambda_k / p (they sum to p);
  loadings ("component matrix", the paper's Table 10, as SPSS prints it) L_jk =
  v_jk sqrt(lambda_k), the correlation between variable j and component k. Sign
  convention: an eigenvector's sign is arbitrary, so each component is oriented to make
  the sum of its loadings positive (a zero sum: its largest |loading| positive). The
  paper's Table 10 satisfies this for all three of its components. Scores of rows are
  z @ v (z = standardised rows, sample std with n - 1), of variance lambda_k.
- Kaiser criterion (Kaiser 1960): keep components with lambda > 1.
- KMO (Kaiser 1970; Kaiser & Rice 1974): with the partial correlations
  q_ij = -S_ij / sqrt(S_ii S_jj), S = R^-1, KMO = sum_{i!=j} r_ij^2 /
  (sum_{i!=j} r_ij^2 + sum_{i!=j} q_ij^2); per variable (MSA_j) the same sums restricted
  to row j.
- Bartlett's test of sphericity (Bartlett 1951): chi2 = -(n - 1 - (2p + 5)/6) ln det R,
  df = p(p - 1)/2, p-value = P(chi2_df > chi2).

R must be non-singular (KMO needs R^-1, Bartlett ln det R), which needs n > p rows and no
exact linear relation between the variables; anything else is a `PcaError`, never NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

# Smallest eigenvalue of R (whose eigenvalues sum to p) below which R counts as singular.
SINGULAR_EIGENVALUE = 1e-10


class PcaError(ValueError):
    """The data cannot support a PCA (too few rows, a constant variable, singular R)."""


@dataclass(frozen=True)
class PcaResult:
    variables: tuple[str, ...]
    n_samples: int
    mean: NDArray[np.float64]  # per variable, for standardising new rows
    std: NDArray[np.float64]  # sample std (n - 1)
    correlation: NDArray[np.float64]  # p x p
    eigenvalues: NDArray[np.float64]  # descending
    eigenvectors: NDArray[np.float64]  # columns, oriented by the sign convention
    loadings: NDArray[np.float64]  # p x p, variables x components
    variance_pct: NDArray[np.float64]
    cumulative_pct: NDArray[np.float64]
    n_components_kaiser: int
    kmo: float
    kmo_per_variable: NDArray[np.float64]
    bartlett_chi2: float
    bartlett_df: int
    bartlett_p: float

    def component_of(self, variable: str) -> tuple[int, float]:
        """(index, sign) of the retained component the variable loads on most.

        Retained = the Kaiser components (the first one if none passes). Multiply that
        component's scores by the sign to make "more of the variable" a higher score.
        """
        j = self.variables.index(variable)
        kept = self.loadings[j, : max(1, self.n_components_kaiser)]
        k = int(np.argmax(np.abs(kept)))
        return k, float(np.sign(kept[k]) or 1.0)

    def scores(self, rows: ArrayLike) -> NDArray[np.float64]:
        """Principal-component scores of rows (n x p) in this analysis' standardisation."""
        x = np.asarray(rows, dtype=float)
        if x.ndim != 2 or x.shape[1] != len(self.variables):
            raise PcaError(f"scores: need rows of {len(self.variables)} variables, got {x.shape}")
        return ((x - self.mean) / self.std) @ self.eigenvectors


def principal_components(data: ArrayLike, variables: Sequence[str]) -> PcaResult:
    """PCA, Kaiser count, KMO and Bartlett's test of the rows of `data` (module docstring)."""
    x = _check_data(data, variables)
    n, p = x.shape
    r = np.atleast_2d(np.corrcoef(x, rowvar=False))  # (p, p): corrcoef's type says it may be scalar
    values, vectors = np.linalg.eigh(r)
    values, vectors = values[::-1], vectors[:, ::-1]
    _check_nonsingular(values, vectors, variables)
    loadings = vectors * np.sqrt(values)
    totals = loadings.sum(axis=0)
    largest = loadings[np.argmax(np.abs(loadings), axis=0), np.arange(p)]
    signs = np.where(totals != 0, np.sign(totals), np.sign(largest))
    vectors, loadings = vectors * signs, loadings * signs
    variance = 100.0 * values / p
    overall, per_variable = kmo(r)
    chi2, df, p_value = bartlett_sphericity(r, n)
    return PcaResult(
        variables=tuple(variables),
        n_samples=n,
        mean=x.mean(axis=0),
        std=x.std(axis=0, ddof=1),
        correlation=r,
        eigenvalues=values,
        eigenvectors=vectors,
        loadings=loadings,
        variance_pct=variance,
        cumulative_pct=np.cumsum(variance),
        n_components_kaiser=int(np.sum(values > 1.0)),
        kmo=overall,
        kmo_per_variable=per_variable,
        bartlett_chi2=chi2,
        bartlett_df=df,
        bartlett_p=p_value,
    )


def kmo(correlation: ArrayLike) -> tuple[float, NDArray[np.float64]]:
    """Kaiser-Meyer-Olkin measure: overall and per variable, from a non-singular R."""
    r = np.asarray(correlation, dtype=float)
    s = np.linalg.inv(r)
    d = np.sqrt(np.diag(s))
    q = -s / np.outer(d, d)
    off = ~np.eye(r.shape[0], dtype=bool)
    r2 = np.where(off, r**2, 0.0)
    q2 = np.where(off, q**2, 0.0)
    total = r2.sum(axis=0) + q2.sum(axis=0)
    if np.any(total == 0):  # 0/0: a variable uncorrelated with every other one
        raise PcaError(
            f"KMO undefined: column {int(np.argmax(total == 0)) + 1} is uncorrelated with all others"
        )
    return float(r2.sum() / total.sum()), r2.sum(axis=0) / total


def bartlett_sphericity(correlation: ArrayLike, n_samples: int) -> tuple[float, int, float]:
    """Bartlett's chi-square, degrees of freedom and p-value for R from n samples."""
    r = np.asarray(correlation, dtype=float)
    p = r.shape[0]
    factor = n_samples - 1 - (2 * p + 5) / 6
    if factor <= 0:
        raise PcaError(
            f"Bartlett's test needs more than {(2 * p + 11) / 6:.1f} rows, got {n_samples}"
        )
    sign, logdet = np.linalg.slogdet(r)
    if sign <= 0:
        raise PcaError("correlation matrix is singular (det R <= 0)")
    chi2 = -factor * logdet
    df = p * (p - 1) // 2
    return float(chi2), df, float(stats.chi2.sf(chi2, df))


def _check_data(data: ArrayLike, variables: Sequence[str]) -> NDArray[np.float64]:
    x = np.asarray(data, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(variables):
        raise PcaError(f"need a table of {len(variables)} variable columns, got shape {x.shape}")
    n, p = x.shape
    if p < 2:
        raise PcaError(f"PCA needs at least 2 variables, got {p}")
    if n <= p:
        raise PcaError(
            f"PCA of {p} variables needs at least {p + 1} rows (samples), got {n}: "
            "the correlation matrix would be singular"
        )
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        i, j = bad[0]
        raise PcaError(f"row {i + 1}, variable {variables[j]}: {x[i, j]!r} is not a finite number")
    spread = x.max(axis=0) - x.min(axis=0)
    scale = np.maximum(np.abs(x).max(axis=0), 1.0)
    flat = np.flatnonzero(spread <= 1e-12 * scale)
    if flat.size:
        raise PcaError(f"variable {variables[flat[0]]} is constant ({x[0, flat[0]]!r}) in all rows")
    return x


def _check_nonsingular(values: NDArray, vectors: NDArray, variables: Sequence[str]) -> None:
    if values[-1] > SINGULAR_EIGENVALUE:
        return
    weights = np.abs(vectors[:, -1])
    involved = [variables[j] for j in np.argsort(weights)[::-1] if weights[j] > 0.1]
    raise PcaError(
        f"correlation matrix is singular (smallest eigenvalue {values[-1]:.2e}): "
        f"{', '.join(involved)} are linearly dependent"
    )
