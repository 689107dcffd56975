"""PCA, KMO and Bartlett against factor_analyzer, numpy and the defining properties."""

import csv
import warnings

import numpy as np
import pytest
from factor_analyzer.factor_analyzer import calculate_bartlett_sphericity, calculate_kmo

from packtherm.deploy import bundled
from packtherm.models.style.features import FEATURE_NAMES
from packtherm.models.style.pca import PcaError, bartlett_sphericity, kmo, principal_components

NAMES = tuple(f"x{j}" for j in range(7))


def _correlated(n=60, seed=3):
    rng = np.random.default_rng(seed)
    latent = rng.normal(size=(n, 3))
    mixing = rng.normal(size=(3, 7))
    return latent @ mixing + 0.5 * rng.normal(size=(n, 7))


def _paper_table():
    with bundled("examples/paper-driver-table.csv").open() as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[c]) for c in FEATURE_NAMES] for r in rows])


def _reference_checks(x, names):
    res = principal_components(x, names)
    with warnings.catch_warnings():  # factor_analyzer warns when it falls back to pinv
        warnings.simplefilter("ignore", UserWarning)
        kmo_per, kmo_all = calculate_kmo(x)
        chi2, p = calculate_bartlett_sphericity(x)
    assert res.kmo == pytest.approx(kmo_all, abs=1e-6)
    np.testing.assert_allclose(res.kmo_per_variable, kmo_per, atol=1e-6)
    assert res.bartlett_chi2 == pytest.approx(chi2, abs=1e-6)
    assert res.bartlett_p == pytest.approx(p, abs=1e-6)
    assert res.bartlett_df == 21
    # Eigenvalues independently: numpy eigh of the correlation, and the SVD of the z-scores.
    r = np.corrcoef(x, rowvar=False)
    np.testing.assert_allclose(res.eigenvalues, np.linalg.eigh(r)[0][::-1], atol=1e-6)
    z = (x - x.mean(0)) / x.std(0, ddof=1)
    sv = np.linalg.svd(z, compute_uv=False)
    np.testing.assert_allclose(res.eigenvalues, sv**2 / (len(x) - 1), atol=1e-6)
    return res


def test_matches_factor_analyzer_and_numpy_on_random_data():
    _reference_checks(_correlated(), NAMES)


def test_matches_factor_analyzer_and_numpy_on_the_paper_table():
    res = _reference_checks(_paper_table(), FEATURE_NAMES)
    assert res.n_samples == 12


def test_loadings_are_variable_component_correlations():
    x = _correlated()
    res = principal_components(x, NAMES)
    scores = res.scores(x)
    for k in range(7):
        direct = [np.corrcoef(x[:, j], scores[:, k])[0, 1] for j in range(7)]
        np.testing.assert_allclose(res.loadings[:, k], direct, atol=1e-9)
    np.testing.assert_allclose(res.loadings @ res.loadings.T, res.correlation, atol=1e-9)
    np.testing.assert_allclose(np.var(scores, axis=0, ddof=1), res.eigenvalues, rtol=1e-9)
    assert np.all(res.loadings.sum(axis=0) > 0)  # the stated sign convention


def test_component_of_picks_the_largest_retained_loading():
    res = principal_components(_correlated(), NAMES)
    kept = res.loadings[:, : res.n_components_kaiser]
    for j, name in enumerate(NAMES):
        k, sign = res.component_of(name)
        assert abs(kept[j, k]) == np.abs(kept[j]).max() and sign * kept[j, k] > 0


def test_percentages_and_kaiser_count():
    res = principal_components(_correlated(), NAMES)
    assert res.variance_pct.sum() == pytest.approx(100.0)
    np.testing.assert_allclose(res.cumulative_pct, np.cumsum(res.eigenvalues) / 7 * 100)
    assert np.all(np.diff(res.eigenvalues) <= 0)
    assert res.n_components_kaiser == int(np.sum(res.eigenvalues > 1))
    assert 1 <= res.n_components_kaiser < 7


def test_units_and_offsets_do_not_matter():
    x = _correlated()
    scaled = x * np.array([1, 3.6, 1e-3, 7, 1, 0.01, 100]) + 42.0
    a, b = principal_components(x, NAMES), principal_components(scaled, NAMES)
    np.testing.assert_allclose(a.eigenvalues, b.eigenvalues, atol=1e-9)
    np.testing.assert_allclose(a.loadings, b.loadings, atol=1e-9)
    assert a.kmo == pytest.approx(b.kmo) and a.bartlett_chi2 == pytest.approx(b.bartlett_chi2)


def test_kmo_and_bartlett_by_hand():
    chi2, df, p = bartlett_sphericity(np.eye(5), 100)  # uncorrelated: no evidence at all
    assert (chi2, df, p) == (pytest.approx(0.0, abs=1e-12), 10, pytest.approx(1.0))
    overall, per = kmo(np.array([[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]))
    # Equicorrelated 0.5: partial r = 0.5 / (1 + 0.5) = 1/3, so KMO = 0.25 / (0.25 + 1/9).
    assert overall == pytest.approx(0.25 / (0.25 + 1 / 9)) and per == pytest.approx([overall] * 3)
    with pytest.raises(PcaError, match="KMO undefined"):
        kmo(np.eye(3))  # 0/0, reported instead of NaN


def test_too_few_rows_is_an_error_not_nan():
    with pytest.raises(PcaError, match="at least 8 rows"):
        principal_components(_correlated()[:7], NAMES)


def test_constant_variable_is_named():
    x = _correlated()
    x[:, 4] = 2.5
    with pytest.raises(PcaError, match="variable x4 is constant"):
        principal_components(x, NAMES)


def test_linearly_dependent_variables_are_named():
    x = _correlated()
    x[:, 6] = x[:, 0] - 2 * x[:, 3]
    with pytest.raises(PcaError, match="singular") as err:
        principal_components(x, NAMES)
    assert all(name in str(err.value) for name in ("x0", "x3", "x6"))


def test_non_finite_value_is_located():
    x = _correlated()
    x[9, 2] = np.nan
    with pytest.raises(PcaError, match="row 10, variable x2"):
        principal_components(x, NAMES)
