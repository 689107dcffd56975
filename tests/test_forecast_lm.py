"""Levenberg-Marquardt as trainlm: the loss only falls, mu adapts, early stopping, restarts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from forecast_helpers import HEAT_SPEC, bundled_cell, tecm_drive

from packtherm.models.forecast.dataset import closed_loop_windows
from packtherm.models.forecast.network import NarxSpec

torch = pytest.importorskip("torch")
lm = pytest.importorskip("packtherm.models.forecast.train_lm")


def _rosenbrock_like():
    """Residuals of a curved least-squares problem where plain Gauss-Newton overshoots."""

    def f(theta):
        x, y = theta[0], theta[1]
        return torch.stack([10.0 * (y - x * x), 1.0 - x, 0.3 * (x * y - 0.8)])

    return [f], torch.tensor([-1.2, 1.0], dtype=torch.float64)


def test_loss_never_rises_and_mu_follows_trainlm():
    chunks, theta0 = _rosenbrock_like()
    s = lm.LMSettings(mu=1e-3, max_epochs=60)
    res = lm.levenberg_marquardt(chunks, theta0, s)
    h = res.history
    assert len(h) > 5
    losses = [float(chunks[0](theta0) @ chunks[0](theta0)) / 3] + [r.train_mse for r in h]
    assert all(b < a for a, b in itertools.pairwise(losses))  # every accepted step lowers it
    assert losses[-1] < 1e-3 * losses[0]
    # mu: the first try uses the initial mu; each rejected try multiplies by mu_inc; an
    # accepted step is taken with that mu, and the next epoch starts from it times mu_dec
    mu_start = s.mu
    for rec in h:
        assert rec.mu == pytest.approx(mu_start * s.mu_inc ** (rec.tries - 1), rel=1e-12)
        mu_start = rec.mu * s.mu_dec
    assert any(r.tries > 1 for r in h), "the problem should force rejected steps (mu up)"
    assert any(b.mu < a.mu for a, b in itertools.pairwise(h)), "and successes (mu down)"


def test_gradient_jacobian_matches_finite_differences():
    chunks, theta0 = _rosenbrock_like()
    jtj, jtr = lm.normal_equations(chunks, theta0)
    eps = 1e-6
    j = np.empty((3, 2))
    for k in range(2):
        d = torch.zeros(2, dtype=torch.float64)
        d[k] = eps
        j[:, k] = ((chunks[0](theta0 + d) - chunks[0](theta0 - d)) / (2 * eps)).numpy()
    r = chunks[0](theta0).numpy()
    np.testing.assert_allclose(jtj.numpy(), j.T @ j, rtol=1e-6)
    np.testing.assert_allclose(jtr.numpy(), j.T @ r, rtol=1e-6)


def test_early_stopping_returns_the_best_validation_epoch():
    chunks, theta0 = _rosenbrock_like()
    vals = iter([5.0, 4.0, 3.0, 3.5, 3.6, 3.7] + [9.0] * 100)  # best after epoch 2
    res = lm.levenberg_marquardt(
        chunks, theta0, lm.LMSettings(max_epochs=50, max_fail=4), val=lambda th: next(vals)
    )
    assert res.stop == "validation"
    assert res.best_epoch == 2 and res.best_val == 3.0
    assert len(res.history) == 6


@pytest.fixture(scope="module")
def drives():
    cell = bundled_cell()
    return [
        tecm_drive(cell, cooling=1.0, n=500, seed=1, split="train", ambient_c=20.0),
        tecm_drive(cell, cooling=0.0, n=500, seed=2, split="train", ambient_c=35.0),
        tecm_drive(cell, cooling=0.5, n=400, seed=3, split="val", ambient_c=28.0),
    ]


def test_fit_records_seeds_and_keeps_the_best_restart(drives):
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2)
    s = lm.TrainSettings(
        restarts=2, seed=5, lm=lm.LMSettings(max_epochs=15), val_stride_s=40, row_stride=1
    )
    res = lm.fit(spec, drives, s)
    seeds = [r["seed"] for r in res.restarts]
    assert seeds == [5, 6] and res.model.metadata["training"]["seeds"] == seeds
    best = min(r["val_closed_loop_mse_k2"] for r in res.restarts)
    assert res.model.metadata["training"]["val_closed_loop_mse_k2"] == best
    # on TECM-made data the heat-form NARX learns the heat well: closed loop within ~10 mK
    assert best < 1e-4
    assert res.model.metadata["training"]["train_drives"] == ["tecm", "tecm"]


def test_closed_loop_fine_tune_and_adam_run(drives):
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2)
    s = lm.TrainSettings(restarts=1, lm=lm.LMSettings(max_epochs=5), closed_loop_epochs=3,
                         closed_loop_stride_s=90, val_stride_s=60)  # fmt: skip
    res = lm.fit(spec, drives, s)
    ft = res.fine_tune
    assert ft is not None and ft["windows"] > 0 and isinstance(ft["kept"], bool)
    w = closed_loop_windows(spec, [drives[2]], 120, 60)
    assert len(w) > 0
    a = lm.fit(spec, drives, lm.TrainSettings(algorithm="adam", restarts=1, adam_epochs=20))
    assert a.restarts[0]["epochs"] >= 1
    with pytest.raises(ValueError, match="train and the val"):
        lm.fit(spec, drives[:2], s)
