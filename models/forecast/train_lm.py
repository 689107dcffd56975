"""Training the NARX network in torch: Levenberg-Marquardt as MATLAB's trainlm, or Adam.

`levenberg_marquardt` minimises the mean square of a residual vector r(theta), given as
chunks of the data. The Jacobian J of each chunk comes from `torch.func`: open loop, one
residual per sample, as per-sample reverse-mode gradients (`vmap(jacrev(...))`); closed
loop, where each residual depends on the whole unrolled window, in forward mode
(`jacfwd`: one pass per parameter, ~100 of them, instead of one per residual). They are
accumulated as J^T J and J^T r, and each epoch solves (J^T J + mu I) d = -J^T r. The damping follows
trainlm: mu starts at 1e-3, a step that does not lower the loss is rejected and retried
with mu x 10, an accepted step divides mu by 10, training stops when mu exceeds 1e10, the
gradient falls below 1e-7, or the validation loss has not improved for `max_fail` epochs
(early stopping: the best-on-validation parameters are returned).

`fit` is the whole recipe: z-score statistics from the training rows; several restarts
with recorded seeds, each trained open loop (series-parallel: true temperatures fed back)
with early stopping on the validation drives; the restart whose closed-loop forecasts of
the validation drives are best is kept; optionally a closed-loop fine-tune over the
forecast horizon (the residuals are the forecast errors of windows of the training
drives), kept only if it lowers the validation closed-loop error.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from typing import Any

import numpy as np
import torch
from torch.func import jacfwd, jacrev, vmap

from . import torch_narx as tn
from .dataset import Drive, OpenLoop, closed_loop_windows, data_hash, of_split, open_loop_rows
from .network import NarxModel, NarxSpec, Normalisation

Residuals = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class Chunk:
    """A block of residuals r(theta) and, optionally, how to get its Jacobian (default jacfwd)."""

    residuals: Residuals
    jacobian: Callable[[torch.Tensor], torch.Tensor] | None = None

    def jac(self, theta: torch.Tensor) -> torch.Tensor:
        with warnings.catch_warnings():  # torch registers its jvp rules with torch.jit once
            warnings.filterwarnings(
                "ignore", "`torch.jit.script` is deprecated", DeprecationWarning
            )
            return (self.jacobian or jacfwd(self.residuals))(theta)


def _chunks(chunks: Sequence[Chunk | Residuals]) -> list[Chunk]:
    return [c if isinstance(c, Chunk) else Chunk(c) for c in chunks]


@dataclass(frozen=True)
class LMSettings:
    """trainlm's parameters (MATLAB defaults but for the epoch limit)."""

    mu: float = 1e-3
    mu_dec: float = 0.1
    mu_inc: float = 10.0
    mu_max: float = 1e10
    max_epochs: int = 100
    max_fail: int = 6
    min_grad: float = 1e-7


@dataclass
class EpochRecord:
    epoch: int
    train_mse: float
    val_mse: float | None
    mu: float  # the damping the accepted step was taken with (or the last one tried)
    tries: int  # (J^T J + mu I) solves this epoch; 1 = accepted at once


@dataclass
class LMResult:
    theta: torch.Tensor
    history: list[EpochRecord]
    stop: str
    best_epoch: int
    best_val: float | None


def _sse(chunks: Sequence[Chunk], theta: torch.Tensor) -> tuple[float, int]:
    s, n = 0.0, 0
    with torch.no_grad():
        for c in chunks:
            r = c.residuals(theta)
            s += float(r @ r)
            n += r.numel()
    return s, n


def normal_equations(
    chunks: Sequence[Chunk | Residuals], theta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """J^T J and J^T r summed over the residual chunks."""
    p = theta.numel()
    jtj = torch.zeros((p, p), dtype=theta.dtype)
    jtr = torch.zeros(p, dtype=theta.dtype)
    for c in _chunks(chunks):
        with torch.no_grad():
            r = c.residuals(theta)
        j = c.jac(theta)
        jtj += j.T @ j
        jtr += j.T @ r
    return jtj, jtr


def levenberg_marquardt(
    chunks: Sequence[Chunk | Residuals],
    theta: torch.Tensor,
    settings: LMSettings = LMSettings(),
    val: Callable[[torch.Tensor], float] | None = None,
    progress: Callable[[EpochRecord], None] | None = None,
) -> LMResult:
    """Minimise the mean square of the concatenated residual chunks (module docstring)."""
    chunks = _chunks(chunks)
    theta = theta.detach().clone()
    sse, n = _sse(chunks, theta)
    mu = settings.mu
    history: list[EpochRecord] = []
    best = theta.clone()
    best_val = val(theta) if val else None
    best_epoch, fails, stop = 0, 0, "max_epochs"
    eye = torch.eye(theta.numel(), dtype=theta.dtype)
    for epoch in range(1, settings.max_epochs + 1):
        jtj, jtr = normal_equations(chunks, theta)
        if float(torch.linalg.vector_norm(jtr)) / n < settings.min_grad:
            stop = "min_grad"
            break
        tries, accepted = 0, False
        while mu <= settings.mu_max:
            tries += 1
            step = torch.linalg.solve(jtj + mu * eye, -jtr)
            cand = theta + step
            sse2, _ = _sse(chunks, cand)
            if math.isfinite(sse2) and sse2 < sse:
                theta, sse, accepted = cand, sse2, True
                rec_mu = mu
                mu *= settings.mu_dec
                break
            mu *= settings.mu_inc
        if not accepted:
            stop = "mu_max"
            break
        v = val(theta) if val else None
        history.append(EpochRecord(epoch, sse / n, v, rec_mu, tries))
        if progress:
            progress(history[-1])
        if v is None or best_val is None or v < best_val:
            best, best_val, best_epoch, fails = theta.clone(), v, epoch, 0
        else:
            fails += 1
            if fails >= settings.max_fail:
                stop = "validation"
                break
    if val is None:
        best, best_epoch = theta, len(history)
    return LMResult(best, history, stop, best_epoch, best_val)


def adam(
    chunks: Sequence[Chunk | Residuals],
    theta: torch.Tensor,
    epochs: int = 300,
    lr: float = 1e-2,
    val: Callable[[torch.Tensor], float] | None = None,
    max_fail: int = 30,
    progress: Callable[[EpochRecord], None] | None = None,
) -> LMResult:
    """Adam on the same loss (full batch per chunk), early stopping on `val` (comparison)."""
    chunks = _chunks(chunks)
    theta = theta.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([theta], lr=lr)
    history: list[EpochRecord] = []
    best, best_val, best_epoch, fails, stop = theta.detach().clone(), None, 0, 0, "max_epochs"
    for epoch in range(1, epochs + 1):
        total, n = 0.0, 0
        for c in chunks:
            opt.zero_grad()
            r = c.residuals(theta)
            loss = (r @ r) / r.numel()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * r.numel()
            n += r.numel()
        with torch.no_grad():
            v = val(theta.detach()) if val else None
        history.append(EpochRecord(epoch, total / n, v, lr, 1))
        if progress:
            progress(history[-1])
        if v is None or best_val is None or v < best_val:
            best, best_val, best_epoch, fails = theta.detach().clone(), v, epoch, 0
        else:
            fails += 1
            if fails >= max_fail:
                stop = "validation"
                break
    return LMResult(best, history, stop, best_epoch, best_val)


# ---------------------------------------------------------------- the recipe


@dataclass(frozen=True)
class TrainSettings:
    """What `fit` does; every field is recorded in the model file."""

    algorithm: str = "lm"  # lm | adam
    restarts: int = 3
    seed: int = 1
    row_stride: int = 2  # open-loop rows: every n-th sample (1 Hz neighbours are near-copies)
    chunk_rows: int = 20000
    lm: LMSettings = field(default_factory=LMSettings)
    horizon_s: int = 120
    val_stride_s: int = 30  # closed-loop validation origins
    closed_loop_epochs: int = 0  # 0: no closed-loop fine-tune
    closed_loop_stride_s: int = 60
    closed_loop_every_s: int = 10  # residual at every n-th step of each window
    closed_loop_chunk: int = 200  # windows per Jacobian chunk
    adam_epochs: int = 300
    adam_lr: float = 1e-2


@dataclass
class FitResult:
    model: NarxModel
    restarts: list[dict[str, Any]]
    fine_tune: dict[str, Any] | None
    seconds: float


def normalisation(spec: NarxSpec, rows: OpenLoop) -> Normalisation:
    """z-score statistics of the training rows (std floored so a constant input is harmless)."""
    ni, nd = len(spec.inputs), len(spec.input_delays)
    x = rows.x
    xin = x[:, : ni * nd].reshape(len(x), nd, ni)
    fb = x[:, ni * nd :]

    def std(a: np.ndarray) -> np.ndarray:
        s = np.std(a, axis=0)
        return np.where(s > 1e-9 * (1.0 + np.abs(np.mean(a, axis=0))), s, 1.0)

    return Normalisation(
        in_mean=xin.reshape(-1, ni).mean(axis=0),
        in_std=std(xin.reshape(-1, ni)),
        fb_mean=float(fb.mean()),
        fb_std=float(std(fb.reshape(-1))),
        out_mean=float(rows.y.mean()),
        out_std=float(std(rows.y)),
    )


def _normalised(spec: NarxSpec, norm: Normalisation, rows: OpenLoop):
    mean, std = norm.columns(spec)
    xn = torch.tensor((rows.x - mean) / std, dtype=tn.DTYPE)
    yn = torch.tensor((rows.y - norm.out_mean) / norm.out_std, dtype=tn.DTYPE)
    return xn, yn


def open_loop_chunks(spec: NarxSpec, xn: torch.Tensor, yn: torch.Tensor, size: int) -> list[Chunk]:
    """Residual chunks over rows of normalised data; Jacobian as per-sample gradients."""

    def one(theta: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return tn.forward(spec, theta, x[None])[0] - y

    per_sample = vmap(jacrev(one), in_dims=(None, 0, 0))

    def make(a: int, b: int) -> Chunk:
        x, y = xn[a:b], yn[a:b]
        return Chunk(
            lambda theta: tn.forward(spec, theta, x) - y, lambda theta: per_sample(theta, x, y)
        )

    return [make(a, min(a + size, len(yn))) for a in range(0, len(yn), size)]


def init_theta(spec: NarxSpec, seed: int) -> torch.Tensor:
    """Random start: W1 ~ U(-1, 1)/sqrt(r), b1 ~ U(-1, 1), w2 ~ U(-1, 1)/sqrt(h), b2 = 0."""
    g = torch.Generator().manual_seed(seed)
    h, r = spec.hidden, spec.n_regressors
    u = lambda *s: 2.0 * torch.rand(*s, generator=g, dtype=tn.DTYPE) - 1.0  # noqa: E731
    return torch.cat(
        [(u(h * r) / math.sqrt(r)), u(h), u(h) / math.sqrt(h), torch.zeros(1, dtype=tn.DTYPE)]
    )


def closed_loop_mse(cl: tn.ClosedLoop, theta: torch.Tensor) -> float:
    """Mean square forecast error (K^2) over all steps of the windows."""
    with torch.no_grad():
        e = cl(theta) - cl.temp_true
        return float(torch.mean(e * e))


def fit(
    spec: NarxSpec,
    drives: Sequence[Drive],
    settings: TrainSettings = TrainSettings(),
    progress: Callable[[str, EpochRecord], None] | None = None,
    threads: int = 1,
) -> FitResult:
    """Train `spec` on the train drives, select on the val drives (module docstring)."""
    # one thread by default: these are small tensors, and on a shared machine a second
    # thread waiting for a busy core made the closed-loop Jacobian 15x slower
    torch.set_num_threads(max(1, min(2, threads)))
    t0 = time.perf_counter()
    train, val = of_split(drives, "train"), of_split(drives, "val")
    if not train or not val:
        raise ValueError("training needs drives of both the train and the val split")
    rows = open_loop_rows(spec, train, settings.row_stride)
    vrows = open_loop_rows(spec, val, settings.row_stride)
    norm = normalisation(spec, rows)
    xn, yn = _normalised(spec, norm, rows)
    vxn, vyn = _normalised(spec, norm, vrows)
    chunks = open_loop_chunks(spec, xn, yn, settings.chunk_rows)

    def val_open(theta: torch.Tensor) -> float:
        with torch.no_grad():
            e = tn.forward(spec, theta, vxn) - vyn
            return float(torch.mean(e * e))

    vcl = tn.ClosedLoop(
        spec, norm, closed_loop_windows(spec, val, settings.horizon_s, settings.val_stride_s)
    )
    restarts: list[dict[str, Any]] = []
    best_theta, best_cl = None, math.inf
    for k in range(settings.restarts):
        seed = settings.seed + k
        theta0 = init_theta(spec, seed)
        tag = f"restart {k + 1} seed {seed}"
        cb = (lambda rec, tag=tag: progress(tag, rec)) if progress else None
        if settings.algorithm == "lm":
            res = levenberg_marquardt(chunks, theta0, settings.lm, val_open, cb)
        elif settings.algorithm == "adam":
            res = adam(
                chunks, theta0, settings.adam_epochs, settings.adam_lr, val_open, progress=cb
            )
        else:
            raise ValueError(f"algorithm must be lm or adam, got {settings.algorithm!r}")
        cl = closed_loop_mse(vcl, res.theta)
        restarts.append(
            {
                "seed": seed,
                "epochs": len(res.history),
                "best_epoch": res.best_epoch,
                "stop": res.stop,
                "train_mse_norm": res.history[res.best_epoch - 1].train_mse
                if res.history and res.best_epoch
                else None,
                "val_open_loop_mse_norm": res.best_val,
                "val_closed_loop_mse_k2": cl,
            }
        )
        if cl < best_cl or best_theta is None:
            best_theta, best_cl = res.theta, cl
    assert best_theta is not None
    fine = None
    if settings.closed_loop_epochs > 0:
        fine = _fine_tune(spec, norm, train, best_theta, vcl, settings, progress)
        if fine["val_closed_loop_mse_k2"] < best_cl:
            best_theta, best_cl = fine.pop("theta"), fine["val_closed_loop_mse_k2"]
            fine["kept"] = True
        else:
            fine.pop("theta")
            fine["kept"] = False
    seconds = time.perf_counter() - t0
    meta = {
        "training": {
            "settings": asdict(settings),
            "data_sha256": data_hash([*train, *val]),
            "train_drives": [d.name for d in train],
            "val_drives": [d.name for d in val],
            "train_rows": len(rows),
            "seeds": [r["seed"] for r in restarts],
            "restarts": restarts,
            "fine_tune": fine,
            "val_closed_loop_mse_k2": best_cl,
            "seconds": round(seconds, 2),
            "torch": torch.__version__,
        }
    }
    return FitResult(tn.to_model(spec, best_theta, norm, meta), restarts, fine, seconds)


def _fine_tune(
    spec: NarxSpec,
    norm: Normalisation,
    train: Sequence[Drive],
    theta: torch.Tensor,
    vcl: tn.ClosedLoop,
    settings: TrainSettings,
    progress: Callable[[str, EpochRecord], None] | None,
) -> dict[str, Any]:
    """LM on closed-loop forecast errors of training windows, early stop on val windows."""
    w = closed_loop_windows(spec, train, settings.horizon_s, settings.closed_loop_stride_s)
    every = settings.closed_loop_every_s
    chunks: list[Chunk] = []
    for a in range(0, len(w), settings.closed_loop_chunk):
        idx = slice(a, a + settings.closed_loop_chunk)
        sub = type(w)(**{k: getattr(w, k)[idx] for k in w.__dataclass_fields__})
        chunks.append(Chunk(partial(tn.ClosedLoop(spec, norm, sub).residuals, every=every)))
    lm = LMSettings(**{**asdict(settings.lm), "max_epochs": settings.closed_loop_epochs})
    cb = (lambda rec: progress("closed loop", rec)) if progress else None
    res = levenberg_marquardt(chunks, theta, lm, lambda th: closed_loop_mse(vcl, th), cb)
    return {
        "theta": res.theta,
        "windows": len(w),
        "epochs": len(res.history),
        "best_epoch": res.best_epoch,
        "stop": res.stop,
        "val_closed_loop_mse_k2": res.best_val,
    }
