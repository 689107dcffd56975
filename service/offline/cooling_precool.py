"""The `precool` controller of `packtherm cooling-sim`: the service's own 1 Hz loop on the chiller.

Each tick, the vehicle's CAN values at that second become a `Sample` the way the 1 Hz
sampler closes one (every input fresh; the current's value the sample's, its RMS over
the second the plant's), and `Pipeline.tick` runs on it exactly as in `packtherm run`:
the Kalman-corrected TECM on the bundled cell file, the bundled NARX forecast, the
pre-cooling advisor. The advisor's `cooling_power_w` (0 while it does not recommend
cooling, at least its minimum while it does) is the chiller's command.

The pipeline is told the chiller's cooling through `Pipeline.tick(cooling_w=...)`: the
heat the coolant took out of the pack over the last tick (what a vehicle's thermal
controller knows from the chiller's reported output and the coolant's temperatures;
here the plant's own figure). The estimator's model removes it, so the estimate stays
right while cooling; the forecast leaves it out, so the advice says what the pack would
do without the chiller, and how much cooling keeps it under the limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.model_file import load_model
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.cooling.chiller import ChillerSpec
from packtherm.models.cooling.loop import Observation
from packtherm.models.estimation.replay import SensorSpec
from packtherm.models.forecast.charge_plan import ChargeWindow
from packtherm.models.vehicle_inputs import VEHICLE_INPUTS
from packtherm.service.errors import UserError
from packtherm.service.onboard.config import ConfigError, ServiceConfig, load_config
from packtherm.service.onboard.pipeline import Pipeline
from packtherm.service.onboard.sampler import Sample

_N = len(VEHICLE_INPUTS)


def precool_config(
    pack: PackLayout,
    passive_w_per_k: float,
    limit_c: float,
    chiller: ChillerSpec,
    sensor: SensorSpec,
    settings: Mapping[str, Any] | None = None,
) -> ServiceConfig:
    """The bundled service configuration for this vehicle: its pack, passive hA and CAN
    temperature sensor, the limit, the chiller's least output as the advice's minimum and
    its coolant lag as the cooler's.
    Only the advice's scenario is forecast (the others feed no decision). `settings`
    (dotted config keys, e.g. {"precool.sigma_margin": 3}) go on top."""
    overrides: dict[str, Any] = {
        "pack.layout": str(pack),
        "pack.cooling_w_per_k": passive_w_per_k,
        "sensor.step_k": sensor.step_k,
        "sensor.noise_k": sensor.noise_k,
        "sensor.lag_s": sensor.lag_s,
        "precool.limit_c": limit_c,
        "precool.min_power_w": chiller.min_cooling_w,
        "precool.cooler_tau_s": chiller.coolant_tau_s,
        "forecast.scenarios": ["heat-average"],
        "forecast.advice_scenario": "heat-average",
    }
    extra = dict(settings or {})
    if "forecast.advice_scenario" in extra and "forecast.scenarios" not in extra:
        extra["forecast.scenarios"] = [extra["forecast.advice_scenario"]]
    overrides.update(extra)
    try:
        return load_config(None, env={}, overrides=overrides)
    except ConfigError as exc:  # a limit or chiller the service's settings refuse
        raise UserError(f"precool: {exc}") from None


class PrecoolController:
    """`Pipeline` + `PrecoolAdvisor` as the chiller's controller (module docstring)."""

    name = "precool"

    def __init__(
        self, config: ServiceConfig, charges: Sequence[ChargeWindow] = (), notice_s: float = 0.0
    ) -> None:
        """`charges` are the drive's timetabled charges, each told to the pipeline as a
        `ChargePlan` from `notice_s` before it starts (none if `notice_s` is 0)."""
        cell = load_cell_parameters(config.cell_path)
        self.charges = tuple(charges) if notice_s > 0.0 else ()
        self.notice_s = notice_s
        self.pipeline = Pipeline(config, cell, load_model(config.model_path))
        self.leads_s: dict[int, float | None] = {}  # sample of each start -> crossing_in_s
        self._last_time_s: float | None = None
        self._asked = False

    def command_w(self, obs: Observation) -> float:
        seen = {
            "speed_kmh": obs.speed_kmh,
            "accel_pedal_pct": obs.pedal_pct,
            "current_a": obs.current_a,
            "voltage_v": obs.voltage_v,
            "soc_pct": obs.soc_pct,
            "temp_c": obs.temp_reading_c,
            "ambient_c": obs.ambient_c,
        }
        # the chiller's cooling and the charge plan are told to the pipeline below
        value = np.array([seen.get(name, math.nan) for name in VEHICLE_INPUTS])
        sample = Sample(
            obs.time_s, obs.k, value, np.zeros(_N), np.isfinite(value), obs.current_rms_a
        )
        dt = 1.0 if self._last_time_s is None else obs.time_s - self._last_time_s
        self._last_time_s = obs.time_s
        plan = next((p for w in self.charges if (p := w.plan_at(obs.time_s, self.notice_s))), None)
        advice = self.pipeline.tick(sample, dt, cooling_w=obs.delivered_w, plan=plan).advice
        command = advice.cooling_power_w if advice is not None else 0.0
        if command > 0.0 and not self._asked:
            self.leads_s[obs.k] = None if advice is None else advice.crossing_in_s
        self._asked = command > 0.0
        return command
