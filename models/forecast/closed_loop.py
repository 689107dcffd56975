"""The closed loop: a NARX model run ahead on future inputs, feeding back its own output.

Indexing: the origin is sample n0 (now, temperature known); step k = 1..H predicts sample
n0 + k from the exogenous features at n0 + k - d (d in `input_delays`; d = 0 is the
sample the step ends at, given by the scenario) and the fed-back temperature at
n0 + k - d (d in `feedback_delays`), which is the history up to n0 and the model's own
predictions after it.

`run_batch` runs B forecasts at once in numpy, one step at a time (the reference
implementation, and fast for thousands of origins at once). `run_one` is the onboard
path for a single forecast. The exogenous part of every step is one matrix product; what
remains is a scalar recurrence through the ReLU units. With one feedback delay that
recurrence is affine once it is known which units are active at each step:
x(k) = A(k) x(k-1) + B(k), x the temperature (heat form) or the fed-back signal
(temperature form). `run_one` guesses the active units from the start temperature,
solves the affine recurrence for all steps at once (`tecm.affine_scan`), re-derives the
active units from that trajectory and repeats until they no longer change. A trajectory
whose active units are the ones it was computed with is the sequential one, exactly;
the first step's units are always right, so each pass fixes at least one more step and
the loop ends, in practice after two or three passes. A model with other feedback delays
runs as a batch of one. Both paths agree to 1e-12 K (tested).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import affine_scan

from .network import NarxModel
from .thermal import thermal_factors


def _exogenous_preactivation(model: NarxModel, x_ext: NDArray[np.float64], h: int):
    """(..., H, hidden): b1 + the input-delay part of W1 r for every step."""
    spec = model.spec
    f = model.folded()
    dmax = spec.max_input_delay
    blocks = [x_ext[..., dmax - d : dmax - d + h, :] for d in spec.input_delays]
    nx = len(spec.inputs) * len(spec.input_delays)
    return np.concatenate(blocks, axis=-1) @ f.w1[:, :nx].T + f.b1


def _feedback_of(model: NarxModel, temp_c, ambient_c):
    return temp_c - ambient_c if model.spec.feedback == "temp_rel_k" else temp_c


def run_batch(
    model: NarxModel,
    x_ext: NDArray[np.float64],
    temp_past_c: NDArray[np.float64],
    ambient_past_c: NDArray[np.float64],
    ambient_future_c: NDArray[np.float64],
    cooling_w_per_k: float,
    heat_gain: float = 1.0,
) -> NDArray[np.float64]:
    """B closed-loop forecasts; returns temperatures (B, H) in degC at n0+1 .. n0+H.

    `heat_gain` multiplies the heat a heat-form model predicts before it warms the pack
    (a cell whose heat differs from the one the model learned, `Forecaster`'s factors).

    x_ext (B, dmax + H, n_inputs): features at n0+1-dmax .. n0+H (dmax the longest input
    delay); temp_past_c, ambient_past_c (B, P): temperature and ambient at n0-P+1 .. n0
    (P the longest feedback delay; the last column is the forecast's start temperature);
    ambient_future_c (B, H).
    """
    spec = model.spec
    f = model.folded()
    b, h = ambient_future_c.shape
    p = spec.max_feedback_delay
    z_exo = _exogenous_preactivation(model, x_ext, h)  # (B, H, hidden)
    nx = len(spec.inputs) * len(spec.input_delays)
    w_fb = f.w1[:, nx:]  # (hidden, n_feedback)
    fb = np.empty((b, p + h))
    fb[:, :p] = _feedback_of(model, temp_past_c[:, -p:], ambient_past_c[:, -p:])
    cols = np.array([p - d for d in spec.feedback_delays])  # fb index of n0+1-d at step 1
    temps = np.empty((b, h))
    temp = temp_past_c[:, -1].astype(float).copy()
    form, target = spec.form, spec.target
    if form == "heat":
        decay, k_per_w = thermal_factors(cooling_w_per_k, spec.thermal_mass_j_per_k)  # type: ignore[arg-type]
        k_per_w *= heat_gain
    for k in range(h):
        z = z_exo[:, k] + fb[:, cols + k] @ w_fb.T
        y = np.maximum(z, 0.0) @ f.w2 + f.b2
        amb = ambient_future_c[:, k]
        if form == "heat":
            temp = amb + (temp - amb) * decay + y * k_per_w
            fb[:, p + k] = _feedback_of(model, temp, amb)
        else:
            fb[:, p + k] = fb[:, p + k - 1] + y if target == "increment" else y
            temp = fb[:, p + k] + amb if spec.feedback == "temp_rel_k" else fb[:, p + k]
        temps[:, k] = temp
    return temps


def run_one(
    model: NarxModel,
    x_ext: NDArray[np.float64],
    temp_past_c: NDArray[np.float64],
    ambient_past_c: NDArray[np.float64],
    ambient_future_c: NDArray[np.float64],
    cooling_w_per_k: float,
    heat_gain: float = 1.0,
) -> NDArray[np.float64]:
    """One forecast (the arguments of `run_batch` without the leading B axis) -> (H,)."""
    if len(model.spec.feedback_delays) == 1 and model.spec.feedback_delays[0] == 1:
        return _run_one_affine(
            model, x_ext, temp_past_c, ambient_past_c, ambient_future_c, cooling_w_per_k,
            heat_gain,
        )  # fmt: skip
    batch = (x_ext[None], temp_past_c[None], ambient_past_c[None], ambient_future_c[None])
    return run_batch(model, *batch, cooling_w_per_k, heat_gain)[0]


def _run_one_affine(
    model: NarxModel,
    x_ext: NDArray[np.float64],
    temp_past_c: NDArray[np.float64],
    ambient_past_c: NDArray[np.float64],
    ambient_future_c: NDArray[np.float64],
    cooling_w_per_k: float,
    heat_gain: float = 1.0,
) -> NDArray[np.float64]:
    """`run_one` for a single feedback delay of 1 s: active-unit iteration (module doc)."""
    spec = model.spec
    f = model.folded()
    h = len(ambient_future_c)
    z_exo = _exogenous_preactivation(model, x_ext, h)  # (H, hidden)
    nx = len(spec.inputs) * len(spec.input_delays)
    w_fb = f.w1[:, nx]  # (hidden,)
    s = 1.0 if spec.feedback == "temp_rel_k" else 0.0
    amb = ambient_future_c
    amb_prev = np.empty(h)  # the ambient of the fed-back sample of each step
    amb_prev[0] = ambient_past_c[-1]
    amb_prev[1:] = amb[:-1]
    t_now = float(temp_past_c[-1])
    heat = spec.form == "heat"
    if heat:
        decay, k_per_w = thermal_factors(cooling_w_per_k, spec.thermal_mass_j_per_k)  # type: ignore[arg-type]
        k_per_w *= heat_gain
        x0 = t_now
    else:
        x0 = t_now - s * float(ambient_past_c[-1])
    wz = f.w2[None, :] * z_exo  # (H, hidden): each unit's output weight x its exogenous part
    w2fb = f.w2 * w_fb
    # loop invariants, hoisted (the same operations in the same order, once)
    s_amb_prev = s * amb_prev
    amb_cooled = amb * (1.0 - decay) if heat else None
    x_prev = np.full(h, x0)  # x(k-1) for k = 1..H, first guess: no change
    active = None
    for _ in range(h + 1):
        fb_prev = x_prev - s_amb_prev if heat else x_prev
        new_active = (z_exo + fb_prev[:, None] * w_fb) > 0.0
        if active is not None and (new_active == active).all():  # same shape: array_equal
            break
        active = new_active
        alpha = f.b2 + (wz * active).sum(axis=1)
        beta = active @ w2fb
        if heat:
            a = decay + k_per_w * beta
            b = amb_cooled + k_per_w * (alpha - beta * s * amb_prev)
        elif spec.target == "increment":
            a, b = 1.0 + beta, alpha
        else:
            a, b = beta, alpha
        x = affine_scan(a, b, x0)
        x_prev = x[:-1]
    return x[1:] if heat else x[1:] + s * amb
