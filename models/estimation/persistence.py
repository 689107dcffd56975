"""The estimator's state as plain JSON types, and back: what a service restart resumes.

{"schema", "states" (the layout's names), "initialised", "x", "P", "ages_s" (inf as null),
"counters", "current_end_a", "current_valid_a", "ambient_k", "previous_reading_k",
"guard" (the NIS window), "band_update", "flicker", "config"}. A state resumes only into
an estimator of the same layout (same TECM cooling, same configuration); otherwise
`from_dict` refuses it with a ValueError naming what differs.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import EstimatorConfig
from .guard import DivergenceGuard
from .temperature_update import TemperatureUpdate

if TYPE_CHECKING:
    from .estimator import Estimator

SCHEMA = "packtherm.estimator-state/1"
NAN = math.nan


def to_dict(est: Estimator, guard: DivergenceGuard, temp: TemperatureUpdate) -> dict[str, Any]:
    """The full state (module docstring)."""
    return {
        "schema": SCHEMA,
        "states": list(est.layout.names),
        "initialised": est.initialised,
        "x": est.x.tolist(),
        "P": est.P.tolist(),
        "ages_s": {k: (None if math.isinf(v) else v) for k, v in est.ages_s.items()},
        "counters": dict(est.counters),
        "current_end_a": est.current_end_a,
        "current_valid_a": est.current_valid_a,
        "ambient_k": None if est.ambient_k != est.ambient_k else est.ambient_k,
        "guard": guard.to_dict(),
        **temp.to_dict(),
        "config": est.config.to_dict(),
    }


def config_of(d: dict[str, Any]) -> EstimatorConfig:
    """The configuration a saved state was made with (its schema checked first)."""
    if d.get("schema") != SCHEMA:
        raise ValueError(f"estimator state: schema must be {SCHEMA!r}, got {d.get('schema')!r}")
    return EstimatorConfig.from_dict(d["config"])


def load(est: Estimator, d: dict[str, Any], guard: DivergenceGuard, temp: TemperatureUpdate):
    """Put a saved state into a new estimator of the saved configuration, in place."""
    if list(est.layout.names) != list(d["states"]):
        raise ValueError(
            f"estimator state: states {d['states']} do not match {list(est.layout.names)}"
        )
    n = est.layout.n
    x = np.array(d["x"], dtype=float)
    p = np.array(d["P"], dtype=float)
    if x.shape != (n,) or p.shape != (n, n):
        raise ValueError("estimator state: x or P has the wrong shape")
    est.initialised = bool(d["initialised"])
    est.x, est.P = x, p
    est.ages_s.update({k: math.inf if v is None else float(v) for k, v in d["ages_s"].items()})
    for k in est.counters:
        est.counters[k] = int(d["counters"].get(k, 0))
    est.current_end_a = float(d["current_end_a"])
    est.current_valid_a = float(d["current_valid_a"])
    est.ambient_k = NAN if d["ambient_k"] is None else float(d["ambient_k"])
    guard.load(d["guard"])
    temp.load(d)
