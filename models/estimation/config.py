"""What the estimator assumes about its sensors and its model: one validated dataclass.

Every noise is a 1-sigma in the unit its name carries. Process noises are per square root
of a second (random walks), so a tick of dt seconds adds variance sigma^2 dt; the
current-proportional terms (`*_rel`) scale with what the tick moved (charge counted, heat
made), which is how a capacity or heat error shows up. Defaults are the ones tuned on the
training and validation reference drives (docs/estimator.md says how); `validate` names
the field in a one-line error.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

# A noise up to this starts auto on the edge update, whatever the step: the default noise,
# which the edge update was tuned with (as a crossing's spread, on a sensor without noise).
# A finer sensor (0.25 degC) told it would otherwise start soft, which costs a noiseless one
# 2.4x (train and val drives, 0.0072 -> 0.0171 K mean RMSE); a noisy one flickers at once.
_EDGE_NOISE_K = 0.02


class EstimatorConfigError(ValueError):
    """An estimator setting is invalid; the message names the field."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Sensor model, measurement and process noises, guards, sigma-point spread."""

    # --- temperature sensor (reading = T_sensor + offset + noise, then quantised to step)
    sensor_step_k: float = 1.0  # quantisation step q (0: not quantised)
    sensor_noise_k: float = 0.02  # noise before the quantisation (and of an unquantised one)
    sensor_lag_s: float = 0.0  # first-order lag time constant (0: none)
    sensor_offset_k: float = 0.0  # known offset, taken off every reading
    sensor_offset_sigma_k: float = 0.0  # > 0: learn an unknown offset with this prior sigma
    edge_sigma_k: float = 0.01  # where a changed reading puts the truth, about the band edge
    band_update: str = "auto"  # "edge": a changed reading is a crossing of the band edge, an
    # estimate that left the band is pulled to the edge it crossed, nothing inside; "soft":
    # each reading's noise-softened band as a likelihood (a flickering, noisy sensor);
    # "auto": soft if sensor_noise_k > 0.05 sensor_step_k and > 0.02 K, else edge until the
    # readings have flickered flicker_count times, then soft
    flicker_window_s: float = 2.0  # a one-step change undone within this is a flicker
    flicker_count: int = 1  # ... and this many of them make "auto" soft
    # --- other measurements
    voltage_noise_v: float = 0.004  # cell voltage: sensor and TECM model error together
    soc_bms_noise: float = 0.003  # BMS SOC's white part, as a fraction (resolution, jitter)
    soc_bms_bias_sigma: float = 0.01  # > 0: its slowly wandering error, a Gauss-Markov state
    # (twice the bench BMS's 0.5 %: one drive's SOC error is one draw of that wander, and
    # the sigma must hold per drive; docs/estimator.md)
    soc_bms_bias_tau_s: float = 600.0  # ... with this correlation time
    use_voltage: bool = True
    voltage_corrects_rc: bool = False  # let the voltage correct U_RC1/U_RC2 (their heat!)
    voltage_bias_sigma_v: float = 0.003  # > 0: a slow voltage bias state (OCV model error)
    q_voltage_bias_v: float = 1e-4  # V/sqrt(s)
    use_temp_sensor: bool = True
    use_soc_bms: bool = True
    init_soc_from_bms: bool = True  # the first tick's SOC from the BMS when it has one
    bms_soc_fresh_s: float = 30.0  # while the BMS SOC is this fresh, the voltage does not
    # correct SOC (on LFP's plateau a millivolt of OCV error is percents of SOC)
    # --- process noise
    q_soc: float = 2e-6  # 1/sqrt(s)
    q_soc_rel: float = 0.05  # of the charge counted in the tick (capacity error)
    q_u_rc_v: float = 0.0  # V/sqrt(s), each RC branch (its variance is heat: E[U^2]/R)
    q_temp_k: float = 1e-4  # K/sqrt(s)
    q_temp_rel: float = 0.05  # of the tick's heating (heat model error)
    q_ln_r_scale: float = 2e-4  # 1/sqrt(s), random walk of ln(resistance factor): ageing is slow
    q_ln_cooling_scale: float = 2e-3  # 1/sqrt(s), random walk of ln(cooling factor)
    q_ln_capacity_scale: float = 1e-4  # 1/sqrt(s), random walk of ln(capacity factor)
    q_ln_heat_scale: float = 5e-4  # 1/sqrt(s), random walk of ln(heat factor)
    q_sensor_offset_k: float = 0.0  # K/sqrt(s), drift of a learned offset
    # --- initial uncertainty
    soak_sigma_k: float = 0.05  # a pack at rest sits at ambient within this
    u_rc_init_sigma_v: float = 1e-4  # at rest; under load |I| R_k of each branch is added
    r_scale_init_sigma: float = 0.3  # of ln(resistance factor)
    cooling_scale_init_sigma: float = 0.5  # of ln(cooling factor)
    capacity_scale_init_sigma: float = 0.1  # of ln(capacity factor): an aged or other cell
    heat_scale_init_sigma: float = 0.1  # of ln(heat factor): a cell file's heat is not the cell's
    soc_init_sigma: float = 0.1  # a given start (resume, or a start from OCV under load)
    # --- which parameters are learned; their sane band
    learn_r_scale: bool = True
    learn_cooling: bool = True  # only where the TECM has cooling (hA > 0)
    learn_capacity: bool = True
    learn_heat_scale: bool = True  # a factor on the heat that warms the cell (model error)
    r_scale_min: float = 0.3
    r_scale_max: float = 3.0
    cooling_scale_min: float = 0.1
    cooling_scale_max: float = 10.0
    capacity_scale_min: float = 0.5
    capacity_scale_max: float = 1.5
    heat_scale_min: float = 0.5
    heat_scale_max: float = 2.0
    # --- guards
    rest_current_c: float = 0.05  # |cell current| below this C-rate counts as at rest
    max_current_c: float = 20.0  # a |cell current| above this C-rate is not a measurement
    current_hold_s: float = 5.0  # a missing current is held this long, then taken as 0
    nis_window_ticks: int = 30  # divergence test: NIS summed over this many ticks ...
    nis_p: float = 1e-6  # ... above its chi-square quantile 1 - nis_p
    divergence_ticks: int = 10  # ... for this many ticks in a row re-initialises
    trust_gate_sigma: float = 3.0  # a temperature innovation beyond this many sigma widens P
    trust_window: int = 20  # the consistency figure: mean NIS of this many sensor updates
    distrust_hold_s: float = 600.0  # the model stays distrusted this long after a widening
    # --- unscented transform (Merwe scaled sigma points)
    ukf_alpha: float = 1.0
    ukf_beta: float = 2.0
    ukf_kappa: float = 0.0

    def __post_init__(self) -> None:
        validate(self)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def band_mode(self) -> str:
        """The band update to start with ('edge' or 'soft'), `band_update` resolved (auto's
        edge turns soft once the readings flicker, `Estimator`)."""
        if self.band_update != "auto":
            return self.band_update
        noisy = self.sensor_noise_k > max(0.05 * self.sensor_step_k, _EDGE_NOISE_K)
        return "soft" if noisy else "edge"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EstimatorConfig:
        """Build from a plain dict; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise EstimatorConfigError(f"unknown estimator setting(s): {', '.join(unknown)}")
        return cls(**d)

    def replace(self, **changes: Any) -> EstimatorConfig:
        """A copy with some fields changed (validated)."""
        return EstimatorConfig.from_dict({**self.to_dict(), **changes})


_NON_NEGATIVE = (
    "sensor_step_k", "sensor_noise_k", "sensor_lag_s", "sensor_offset_sigma_k", "edge_sigma_k",
    "q_soc", "q_soc_rel", "q_u_rc_v", "q_temp_k", "q_temp_rel", "q_ln_r_scale",
    "q_ln_cooling_scale", "q_sensor_offset_k", "rest_current_c", "current_hold_s",
    "voltage_bias_sigma_v", "q_voltage_bias_v", "q_ln_capacity_scale", "soc_bms_bias_sigma",
    "bms_soc_fresh_s", "q_ln_heat_scale", "distrust_hold_s",
)  # fmt: skip
_POSITIVE = (
    "voltage_noise_v", "soc_bms_noise", "soak_sigma_k", "u_rc_init_sigma_v",
    "r_scale_init_sigma", "cooling_scale_init_sigma", "soc_init_sigma", "r_scale_min",
    "cooling_scale_min", "ukf_alpha", "max_current_c", "capacity_scale_init_sigma",
    "capacity_scale_min", "soc_bms_bias_tau_s", "flicker_window_s", "heat_scale_init_sigma",
    "heat_scale_min", "trust_gate_sigma",
)  # fmt: skip
_BOOLS = (
    "use_voltage", "use_temp_sensor", "use_soc_bms", "init_soc_from_bms", "learn_r_scale",
    "learn_cooling", "voltage_corrects_rc", "learn_capacity", "learn_heat_scale",
)  # fmt: skip
_INTS = ("nis_window_ticks", "divergence_ticks", "flicker_count", "trust_window")


def validate(c: EstimatorConfig) -> None:
    """Raise `EstimatorConfigError` naming the first invalid field."""
    for name in _BOOLS:
        if not isinstance(getattr(c, name), bool):
            raise EstimatorConfigError(f"{name} must be true or false, got {getattr(c, name)!r}")
    for name in _INTS:
        v = getattr(c, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise EstimatorConfigError(f"{name} must be an integer >= 1, got {v!r}")
    for f in fields(c):
        if f.name in _BOOLS or f.name in _INTS:
            continue
        v = getattr(c, f.name)
        if f.name == "band_update":
            continue
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise EstimatorConfigError(f"{f.name} must be a finite number, got {v!r}")
    for name in _NON_NEGATIVE:
        if getattr(c, name) < 0:
            raise EstimatorConfigError(f"{name} must be >= 0, got {getattr(c, name)}")
    for name in _POSITIVE:
        if not getattr(c, name) > 0:
            raise EstimatorConfigError(f"{name} must be > 0, got {getattr(c, name)}")
    if not c.r_scale_min < 1.0 < c.r_scale_max:
        raise EstimatorConfigError(
            f"r_scale_min < 1 < r_scale_max required, got {c.r_scale_min} and {c.r_scale_max}"
        )
    if not c.cooling_scale_min < 1.0 < c.cooling_scale_max:
        raise EstimatorConfigError(
            "cooling_scale_min < 1 < cooling_scale_max required, got "
            f"{c.cooling_scale_min} and {c.cooling_scale_max}"
        )
    if c.band_update not in ("auto", "edge", "soft"):
        raise EstimatorConfigError(
            f"band_update must be 'auto', 'edge' or 'soft', got {c.band_update!r}"
        )
    if not c.capacity_scale_min < 1.0 < c.capacity_scale_max:
        raise EstimatorConfigError(
            "capacity_scale_min < 1 < capacity_scale_max required, got "
            f"{c.capacity_scale_min} and {c.capacity_scale_max}"
        )
    if not c.heat_scale_min < 1.0 < c.heat_scale_max:
        raise EstimatorConfigError(
            "heat_scale_min < 1 < heat_scale_max required, got "
            f"{c.heat_scale_min} and {c.heat_scale_max}"
        )
    if not 0.0 < c.nis_p < 0.5:
        raise EstimatorConfigError(f"nis_p must be in (0, 0.5), got {c.nis_p}")
    if not 0.0 < c.soc_bms_noise < 1.0:
        raise EstimatorConfigError(f"soc_bms_noise must be in (0, 1), got {c.soc_bms_noise}")
