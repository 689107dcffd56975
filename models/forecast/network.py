"""The NARX network: what it reads (`NarxSpec`), its weights (`NarxModel`), one step in numpy.

One hidden layer of ReLU units and a linear output (paper eq. 21-22, 6-7-1 by default):

    y(t) = w2 . relu(W1 r(t) + b1) + b2,   r(t) = [x(t - d) for d in input_delays,
                                                 f(t - d) for d in feedback_delays]

with x the named exogenous features (`channels.FEATURES`) and f the fed-back temperature
(`feedback`: relative to ambient, `temp_rel_k`, or absolute, `temp_c` as in the paper).
Regressors and output are z-scored with statistics stored in the model; `folded()` moves
them into the weights so the runtime works in physical units.

Two forms, both closed-loop NARX forecasts:
- `temperature`: y is the fed-back temperature itself (`target="level"`, the paper's
  form) or its one-second increment (`target="increment"`).
- `heat`: y is the cell's mean heat rate over the second ending at t (W); the lumped
  thermal model (mass m c, cooling hA towards ambient, exact for a constant heat rate over
  the step, as the TECM's) turns it into the next temperature, which is fed back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .channels import FEATURES

FORMS = ("temperature", "heat")
TARGETS = {"temperature": ("level", "increment"), "heat": ("heat_w",)}
FEEDBACKS = ("temp_rel_k", "temp_c")


@dataclass(frozen=True)
class NarxSpec:
    """The structure of a NARX model: inputs, delays, form; everything but the weights."""

    form: str = "temperature"
    target: str = "level"
    inputs: tuple[str, ...] = ()
    input_delays: tuple[int, ...] = (1, 2)
    feedback: str = "temp_c"
    feedback_delays: tuple[int, ...] = (1, 2)
    hidden: int = 7
    thermal_mass_j_per_k: float | None = None  # heat form: the m c the heat targets used

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "input_delays", tuple(int(d) for d in self.input_delays))
        object.__setattr__(self, "feedback_delays", tuple(int(d) for d in self.feedback_delays))
        problem = self.problem()
        if problem:
            raise ValueError(problem)

    def problem(self) -> str | None:
        """What is wrong with this spec, or None."""
        if self.form not in FORMS:
            return f"form must be one of {', '.join(FORMS)}, got {self.form!r}"
        if self.target not in TARGETS[self.form]:
            return f"target of the {self.form} form must be {' or '.join(TARGETS[self.form])}"
        if not self.inputs:
            return "no inputs"
        unknown = [n for n in self.inputs if n not in FEATURES]
        if unknown:
            return f"unknown input(s) {', '.join(unknown)} (known: {', '.join(FEATURES)})"
        if len(set(self.inputs)) != len(self.inputs):
            return "an input is listed twice"
        if self.feedback not in FEEDBACKS:
            return f"feedback must be one of {', '.join(FEEDBACKS)}, got {self.feedback!r}"
        for name, delays, low in (
            ("input_delays", self.input_delays, 0),
            ("feedback_delays", self.feedback_delays, 1),
        ):
            if not delays or list(delays) != sorted(set(delays)) or delays[0] < low:
                return f"{name} must be increasing integers >= {low}, got {list(delays)}"
            if delays[-1] > 600:
                return f"{name} longer than 600 s"
        if self.hidden < 1:
            return f"hidden units must be >= 1, got {self.hidden}"
        if self.form == "heat" and not (
            self.thermal_mass_j_per_k is not None and self.thermal_mass_j_per_k > 0
        ):
            return "the heat form needs thermal_mass_j_per_k > 0"
        return None

    @property
    def n_regressors(self) -> int:
        return len(self.inputs) * len(self.input_delays) + len(self.feedback_delays)

    @property
    def max_input_delay(self) -> int:
        return self.input_delays[-1]

    @property
    def max_feedback_delay(self) -> int:
        return self.feedback_delays[-1]

    @property
    def name(self) -> str:
        """The forecaster's name in reports: narx-temperature or narx-heat."""
        return f"narx-{self.form}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "form": self.form,
            "target": self.target,
            "inputs": list(self.inputs),
            "input_delays": list(self.input_delays),
            "feedback": self.feedback,
            "feedback_delays": list(self.feedback_delays),
            "hidden": self.hidden,
            "thermal_mass_j_per_k": self.thermal_mass_j_per_k,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NarxSpec:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


@dataclass(frozen=True)
class Normalisation:
    """z-scores: per input feature (shared by its delays), the feedback, the output."""

    in_mean: NDArray[np.float64]
    in_std: NDArray[np.float64]
    fb_mean: float
    fb_std: float
    out_mean: float
    out_std: float

    def columns(self, spec: NarxSpec) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and std of each regressor column, in `NarxSpec` order."""
        nd, nf = len(spec.input_delays), len(spec.feedback_delays)
        mean = np.concatenate([np.tile(self.in_mean, nd), np.full(nf, self.fb_mean)])
        std = np.concatenate([np.tile(self.in_std, nd), np.full(nf, self.fb_std)])
        return mean, std


@dataclass(frozen=True)
class Folded:
    """Weights with the normalisation folded in: y = w2 . relu(w1 r + b1) + b2, r physical."""

    w1: NDArray[np.float64]
    b1: NDArray[np.float64]
    w2: NDArray[np.float64]
    b2: float


@dataclass(frozen=True)
class NarxModel:
    """A trained NARX network: spec, weights (normalised space), normalisation, metadata."""

    spec: NarxSpec
    w1: NDArray[np.float64]  # (hidden, n_regressors)
    b1: NDArray[np.float64]  # (hidden,)
    w2: NDArray[np.float64]  # (hidden,)
    b2: float
    norm: Normalisation
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name

    def folded(self) -> Folded:
        """The same network in physical units (computed once, cached)."""
        cached = self.__dict__.get("_folded")
        if cached is not None:
            return cached
        mean, std = self.norm.columns(self.spec)
        w1 = self.w1 / std
        b1 = self.b1 - w1 @ mean
        w2 = self.w2 * self.norm.out_std
        b2 = float(self.b2) * self.norm.out_std + self.norm.out_mean
        f = Folded(w1, b1, w2, b2)
        object.__setattr__(self, "_folded", f)
        return f

    def predict_rows(self, regressors: NDArray[np.float64]) -> NDArray[np.float64]:
        """Outputs for an (n, n_regressors) block of physical regressors (open loop)."""
        f = self.folded()
        h = np.maximum(regressors @ f.w1.T + f.b1, 0.0)
        return h @ f.w2 + f.b2


def regressors(
    spec: NarxSpec,
    features: NDArray[np.float64],
    feedback: NDArray[np.float64],
    rows: NDArray[np.intp],
) -> NDArray[np.float64]:
    """Open-loop (series-parallel) regressors at sample indices `rows` of one series.

    `features` is (n, len(inputs)), `feedback` (n,) the true fed-back signal; every row
    must have its delays inside the series (rows >= the longest delay).
    """
    rows = np.asarray(rows, dtype=np.intp)
    n_in = features.shape[1]
    nx = n_in * len(spec.input_delays)
    out = np.empty((len(rows), nx + len(spec.feedback_delays)))  # filled in place: no stack
    for k, d in enumerate(spec.input_delays):
        out[:, k * n_in : (k + 1) * n_in] = features[rows - d]
    for k, d in enumerate(spec.feedback_delays):
        out[:, nx + k] = feedback[rows - d]
    return out
