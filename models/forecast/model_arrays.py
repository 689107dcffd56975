"""The NARX model as plain arrays: what the model file holds, checked on the way in.

Arrays: `w1` (hidden, n_regressors), `b1` (hidden,), `w2` (hidden,), `b2` (1,),
`in_mean`/`in_std` (n_inputs,), `fb_mean`/`fb_std`/`out_mean`/`out_std` (1,), and `meta`, a
0-d unicode array holding JSON: the schema, the `NarxSpec` (form, target, input names,
delays, feedback, hidden units, m c) and free metadata (training data hash, seeds,
metrics, the command that made it). `model_from_arrays` checks every array's dtype, shape
and finiteness against the spec and raises one `ModelFileError` naming the problem; the
file itself (an `.npz` read without pickles) is `packtherm.drivers.model_file`'s.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .network import NarxModel, NarxSpec, Normalisation

SCHEMA = "packtherm.narx/1"
ARRAYS = ("w1", "b1", "w2", "b2", "in_mean", "in_std", "fb_mean", "fb_std", "out_mean", "out_std")


class ModelFileError(ValueError):
    """A model file cannot be used; the message names the file and what is wrong."""


def model_to_arrays(model: NarxModel) -> dict[str, np.ndarray]:
    """The arrays of the model file (`meta` a 0-d JSON string, the rest float64)."""
    meta = {"schema": SCHEMA, "spec": model.spec.to_dict(), "metadata": model.metadata}
    n = model.norm
    arrays = {
        "w1": model.w1,
        "b1": model.b1,
        "w2": model.w2,
        "b2": np.array([model.b2]),
        "in_mean": n.in_mean,
        "in_std": n.in_std,
        "fb_mean": np.array([n.fb_mean]),
        "fb_std": np.array([n.fb_std]),
        "out_mean": np.array([n.out_mean]),
        "out_std": np.array([n.out_std]),
    }
    out = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
    return {"meta": np.array(json.dumps(meta, sort_keys=True)), **out}


def model_from_arrays(data: dict[str, np.ndarray]) -> NarxModel:
    """The model the arrays describe; any problem -> `ModelFileError` naming it."""
    meta = _meta(data)
    try:
        spec = NarxSpec.from_dict(meta["spec"])
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"spec: {exc}") from None
    missing = [k for k in ARRAYS if k not in data]
    if missing:
        raise ModelFileError(f"missing array(s) {', '.join(missing)}")
    h, r, ni = spec.hidden, spec.n_regressors, len(spec.inputs)
    shapes = {
        "w1": (h, r), "b1": (h,), "w2": (h,), "b2": (1,), "in_mean": (ni,), "in_std": (ni,),
        "fb_mean": (1,), "fb_std": (1,), "out_mean": (1,), "out_std": (1,),
    }  # fmt: skip
    arrays: dict[str, np.ndarray] = {}
    for k, shape in shapes.items():
        a = data[k]
        if a.dtype.kind != "f":
            raise ModelFileError(f"array '{k}' is {a.dtype}, not floating point")
        if a.shape != shape:
            raise ModelFileError(f"array '{k}' has shape {a.shape}, the spec needs {shape}")
        if not np.all(np.isfinite(a)):
            raise ModelFileError(f"array '{k}' contains NaN or infinity")
        arrays[k] = a.astype(np.float64)
    for k in ("in_std", "fb_std", "out_std"):
        if np.any(arrays[k] <= 0):
            raise ModelFileError(f"array '{k}' must be positive (a normalisation scale)")
    norm = Normalisation(
        in_mean=arrays["in_mean"],
        in_std=arrays["in_std"],
        fb_mean=float(arrays["fb_mean"][0]),
        fb_std=float(arrays["fb_std"][0]),
        out_mean=float(arrays["out_mean"][0]),
        out_std=float(arrays["out_std"][0]),
    )
    metadata = meta.get("metadata", {})
    if not isinstance(metadata, dict):
        raise ModelFileError("'metadata' must be a mapping")
    return NarxModel(
        spec, arrays["w1"], arrays["b1"], arrays["w2"], float(arrays["b2"][0]), norm, metadata
    )


def _meta(data: dict[str, np.ndarray]) -> dict[str, Any]:
    if "meta" not in data:
        raise ModelFileError("missing 'meta' (the JSON header)")
    m = data["meta"]
    if m.dtype.kind != "U" or m.shape != ():
        raise ModelFileError("'meta' must be one JSON string")
    try:
        meta = json.loads(str(m))
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"'meta' is not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise ModelFileError("'meta' is nested too deeply to be a model's metadata") from None
    if not isinstance(meta, dict):
        raise ModelFileError("'meta' must be a JSON object")
    if meta.get("schema") != SCHEMA:
        raise ModelFileError(f"schema must be '{SCHEMA}', got {meta.get('schema')!r}")
    if not isinstance(meta.get("spec"), dict):
        raise ModelFileError("'meta' has no 'spec' object")
    return meta
