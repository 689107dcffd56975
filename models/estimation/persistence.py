"""The estimator's state as plain JSON types, and back: what a service restart resumes.

{"schema", "states" (the layout's names), "initialised", "x", "P", "ages_s" (inf as null),
"counters", "current_end_a", "current_valid_a", "ambient_k", "previous_reading_k",
"guard" (the NIS window), "band_update", "flicker", "trust" (the consistency window and the
last widening), "config"}. A state resumes only into an estimator of the same layout
(same TECM cooling, same configuration); otherwise `from_dict` refuses it with a
ValueError naming what differs.

A state of schema /1 (saved before the heat factor and the consistency watch) resumes with
the heat factor at its prior, uncorrelated with the rest, and a fresh consistency window:
what the filter had learned is kept, and what it never learned starts where a new filter
would.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .config import EstimatorConfig
from .guard import DivergenceGuard
from .layout import StateLayout
from .temperature_update import TemperatureUpdate
from .trust import ModelTrust


class FilterState(Protocol):
    """What of the estimator is saved and loaded here (the `Estimator` has it)."""

    layout: StateLayout
    config: EstimatorConfig
    initialised: bool
    x: NDArray[np.float64]
    P: NDArray[np.float64]
    ages_s: dict[str, float]
    counters: dict[str, int]
    current_end_a: float
    current_valid_a: float
    ambient_k: float


SCHEMA = "packtherm.estimator-state/2"
SCHEMA_V1 = "packtherm.estimator-state/1"
NAN = math.nan
# states a /1 state lacks, each with the setting of its prior sigma
_NEW_IN_V2 = {"ln_heat_scale": "heat_scale_init_sigma"}


def to_dict(
    est: FilterState, guard: DivergenceGuard, temp: TemperatureUpdate, trust: ModelTrust
) -> dict[str, Any]:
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
        "trust": trust.to_dict(),
        "config": est.config.to_dict(),
    }


def config_of(d: dict[str, Any]) -> EstimatorConfig:
    """The configuration a saved state was made with (its schema checked first)."""
    if d.get("schema") not in (SCHEMA, SCHEMA_V1):
        raise ValueError(
            f"estimator state: schema must be {SCHEMA!r} (or {SCHEMA_V1!r}), "
            f"got {d.get('schema')!r}"
        )
    return EstimatorConfig.from_dict(d["config"])


def load(
    est: FilterState,
    d: dict[str, Any],
    guard: DivergenceGuard,
    temp: TemperatureUpdate,
    trust: ModelTrust,
) -> None:
    """Put a saved state into a new estimator of the saved configuration, in place."""
    names = list(est.layout.names)
    saved = list(d["states"])
    x = np.array(d["x"], dtype=float)
    p = np.array(d["P"], dtype=float)
    if x.shape != (len(saved),) or p.shape != (len(saved), len(saved)):
        raise ValueError("estimator state: x or P has the wrong shape")
    if d["schema"] == SCHEMA_V1:
        x, p, saved = _with_new_states(x, p, saved, names, est.config)
    if names != saved:
        raise ValueError(f"estimator state: states {d['states']} do not match {names}")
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
    trust.load(d.get("trust", {}))


def _with_new_states(x, p, saved: list[str], names: list[str], cfg: EstimatorConfig):
    """A /1 state's x and P with the states it lacks inserted at their priors."""
    missing = [n for n in names if n not in saved]
    if any(n not in _NEW_IN_V2 for n in missing) or any(n not in names for n in saved):
        return x, p, saved  # another layout: refused by the caller, naming both
    order = [saved.index(n) if n in saved else -1 for n in names]
    x1 = np.zeros(len(names))
    p1 = np.zeros((len(names), len(names)))
    for a, i in enumerate(order):
        if i < 0:
            p1[a, a] = getattr(cfg, _NEW_IN_V2[names[a]]) ** 2
            continue
        x1[a] = x[i]
        for b, j in enumerate(order):
            if j >= 0:
                p1[a, b] = p[i, j]
    return x1, p1, names
