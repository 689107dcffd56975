"""The NARX network in torch (training only): one flat parameter vector, open and closed loop.

The same equations as `network` and `closed_loop`, in the normalised space the weights
live in, written as pure functions of a flat parameter vector `theta` so that
`torch.func.jacfwd` can differentiate the residuals. float64 throughout: the runtime is
float64 numpy, and the closed loop must agree with it to 1e-5 K over 120 steps.
"""

from __future__ import annotations

import numpy as np
import torch

from .dataset import Windows
from .network import NarxModel, NarxSpec, Normalisation
from .thermal import thermal_factors

DTYPE = torch.float64


def n_params(spec: NarxSpec) -> int:
    h, r = spec.hidden, spec.n_regressors
    return h * r + h + h + 1


def unpack(spec: NarxSpec, theta: torch.Tensor):
    """(W1 (h, r), b1 (h,), w2 (h,), b2 ()) views of `theta`."""
    h, r = spec.hidden, spec.n_regressors
    w1 = theta[: h * r].reshape(h, r)
    b1 = theta[h * r : h * r + h]
    w2 = theta[h * r + h : h * r + 2 * h]
    b2 = theta[h * r + 2 * h]
    return w1, b1, w2, b2


def pack(model: NarxModel) -> torch.Tensor:
    """The flat parameter vector of a model."""
    parts = [model.w1.ravel(), model.b1, model.w2, [model.b2]]
    return torch.tensor(np.concatenate([np.asarray(p, dtype=float) for p in parts]), dtype=DTYPE)


def to_model(
    spec: NarxSpec, theta: torch.Tensor, norm: Normalisation, metadata: dict | None = None
) -> NarxModel:
    w1, b1, w2, b2 = (t.detach().cpu().numpy().copy() for t in unpack(spec, theta))
    return NarxModel(spec, w1, b1, w2, float(b2), norm, dict(metadata or {}))


def forward(spec: NarxSpec, theta: torch.Tensor, xn: torch.Tensor) -> torch.Tensor:
    """Normalised outputs for normalised regressors (n, r)."""
    w1, b1, w2, b2 = unpack(spec, theta)
    return torch.relu(xn @ w1.T + b1) @ w2 + b2


class ClosedLoop:
    """Closed-loop forecasts of a set of windows as a function of `theta` (normalised weights).

    Built once per window set: the exogenous regressors are normalised and stacked here;
    `__call__(theta)` unrolls the H steps (W, H) in degC.
    """

    def __init__(self, spec: NarxSpec, norm: Normalisation, w: Windows) -> None:
        self.spec, self.norm = spec, norm
        h = w.ambient_future_c.shape[1]
        dmax = spec.max_input_delay
        blocks = [w.x_ext[:, dmax - d : dmax - d + h, :] for d in spec.input_delays]
        x = np.concatenate(blocks, axis=-1)
        nd = len(spec.input_delays)
        mean = np.tile(norm.in_mean, nd)
        std = np.tile(norm.in_std, nd)
        self.xn = torch.tensor((x - mean) / std, dtype=DTYPE)  # (W, H, nx)
        self.temp_past = torch.tensor(w.temp_past_c, dtype=DTYPE)
        self.amb_past = torch.tensor(w.ambient_past_c, dtype=DTYPE)
        self.amb_future = torch.tensor(w.ambient_future_c, dtype=DTYPE)
        self.temp_true = torch.tensor(w.temp_true_c, dtype=DTYPE)
        if spec.form == "heat":
            f = [thermal_factors(c, spec.thermal_mass_j_per_k) for c in w.cooling_w_per_k]  # type: ignore[arg-type]
            self.decay = torch.tensor([a for a, _ in f], dtype=DTYPE)
            self.k_per_w = torch.tensor([b for _, b in f], dtype=DTYPE)
        self.h = h

    def _fb(self, temp: torch.Tensor, amb: torch.Tensor) -> torch.Tensor:
        return temp - amb if self.spec.feedback == "temp_rel_k" else temp

    def __call__(self, theta: torch.Tensor) -> torch.Tensor:
        spec, norm = self.spec, self.norm
        w1, b1, w2, b2 = unpack(spec, theta)
        nx = self.xn.shape[-1]
        z_exo = self.xn @ w1[:, :nx].T + b1  # (W, H, hidden)
        w_fb = w1[:, nx:]
        p = spec.max_feedback_delay
        fbs = list(self._fb(self.temp_past, self.amb_past).unbind(1))  # p tensors (W,)
        temp = self.temp_past[:, -1]
        out = []
        for k in range(self.h):
            past = torch.stack([fbs[p - d + k] for d in spec.feedback_delays], dim=1)
            z = z_exo[:, k] + ((past - norm.fb_mean) / norm.fb_std) @ w_fb.T
            y = (torch.relu(z) @ w2 + b2) * norm.out_std + norm.out_mean
            amb = self.amb_future[:, k]
            if spec.form == "heat":
                temp = amb + (temp - amb) * self.decay + y * self.k_per_w
                fbs.append(self._fb(temp, amb))
            else:
                fbs.append(fbs[-1] + y if spec.target == "increment" else y)
                temp = fbs[-1] + amb if spec.feedback == "temp_rel_k" else fbs[-1]
            out.append(temp)
        return torch.stack(out, dim=1)

    def residuals(self, theta: torch.Tensor, every: int = 1) -> torch.Tensor:
        """Forecast minus truth (K) at every `every`-th step of each window, flattened."""
        err = self(theta) - self.temp_true
        return err[:, every - 1 :: every].reshape(-1)
