"""One tick of the onboard service: a 1 Hz sample in; estimate, forecasts, advice out.

    sample (1 Hz, NaN where stale) -> inputs (constants for what the vehicle does not send,
    acceleration from speed) -> Kalman-corrected TECM -> input history and style tracker
    -> one closed-loop forecast per scenario -> pre-cooling advice

No I/O and no clock here: `Runner` decides when a tick happens and what is published, so
the same pipeline runs on a live bus, on a replayed log and in the benchmark. The state
that must survive a restart (estimator, input history, advisor, grid excursions) goes
through `state()` / `restore()`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from packtherm.models.cell.excursions import GridExcursions
from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import Tecm, TecmState
from packtherm.models.estimation import Estimate, Estimator, EstimatorConfig
from packtherm.models.forecast import Forecast, Forecaster, ForecastError, InputHistory, NarxModel
from packtherm.models.forecast.charge_plan import ChargePlan, ChargePlanError
from packtherm.models.forecast.forecaster import HeatFactors
from packtherm.models.forecast.precool import Advice, PrecoolAdvisor
from packtherm.models.numbers import json_number
from packtherm.models.style.tracker import StyleState, StyleTracker
from packtherm.models.units import KELVIN, accel_from_speed_mps2
from packtherm.models.vehicle_inputs import (
    COOLING_INPUT,
    OPTIONAL_INPUTS,
    PLAN_INPUTS,
    VEHICLE_INPUTS,
)
from packtherm.service.onboard.config import ServiceConfig
from packtherm.service.onboard.sampler import CURRENT, Sample

_INDEX = {name: k for k, name in enumerate(VEHICLE_INPUTS)}
# how far ahead the advice looks while a charge is announced (its end, at most this far)
PLAN_LOOKAHEAD_S = 900


@dataclass(frozen=True)
class TickInputs:
    """The model inputs of one tick (NaN where stale and no constant stands in)."""

    speed_kmh: float
    accel_mps2: float
    pedal_pct: float
    current_a: float
    current_rms_a: float
    voltage_v: float
    soc_pct: float
    temp_c: float
    ambient_c: float
    cooling_w: float = 0.0  # the active cooler's heat removal, W for the pack (0: none known)
    plan: ChargePlan | None = None  # the charge the vehicle announces (None: none)


@dataclass(frozen=True)
class TickResult:
    tick: int
    inputs: TickInputs
    estimate: Estimate
    forecasts: dict[str, Forecast]  # by scenario; empty while the estimator initialises
    advice: Advice | None
    compute_s: float


@dataclass
class PipelineCounters:
    ticks: int = 0
    stale_ticks: int = 0  # ticks with no valid input at all
    forecast_errors: int = 0
    inputs_stale: dict[str, int] = field(
        default_factory=lambda: {n: 0 for n in VEHICLE_INPUTS if n not in PLAN_INPUTS}
    )
    plan_ticks: int = 0  # ticks with an announced charge
    plans_rejected: int = 0  # ticks whose announced charge could not be one
    last_plan_error: str = ""


class Pipeline:
    """Estimator, history, tracker, forecaster and advisor for one vehicle."""

    def __init__(self, config: ServiceConfig, cell: CellParameters, model: NarxModel | str):
        self.config = config
        self.tecm = Tecm(cell, config.pack, config.cooling_w_per_k)
        self.estimator = Estimator(self.tecm, EstimatorConfig.from_dict(config.estimator))
        self.forecaster = Forecaster(model, cell, config.pack, config.cooling_w_per_k)
        self.history = InputHistory(capacity=self.forecaster.history_needed(config.horizon_s) + 60)
        self.tracker = StyleTracker()
        pack_mass = config.pack.cells * cell.thermal_mass_j_per_k
        self.advisor = PrecoolAdvisor(config.precool, pack_mass)
        self.counters = PipelineCounters()
        self.cell = cell
        self.excursions = GridExcursions(cell)  # where the estimate left the parameter grid
        self._constants = dict(config.input_constants)
        # an optional input the vehicle does not send is none, not stale; nor is a charge
        # plan nobody announces
        self._not_sent = {n for n in OPTIONAL_INPUTS if n not in config.can.signals}
        self._not_sent.update(PLAN_INPUTS)
        self._prev_speed_kmh = math.nan
        self._tick = 0

    # ------------------------------------------------------------------ one tick

    def inputs(self, sample: Sample, dt_s: float) -> TickInputs:
        """The tick's inputs from a sample: constants where configured, accel from speed."""
        v = np.asarray(sample.value, dtype=float).tolist()  # Python floats, in one call
        for name, k in _INDEX.items():
            if v[k] != v[k]:
                if name not in self._not_sent:
                    self.counters.inputs_stale[name] += 1
                if name in self._constants:
                    v[k] = self._constants[name]
        speed = v[_INDEX["speed_kmh"]]
        prev, self._prev_speed_kmh = self._prev_speed_kmh, speed
        accel = accel_from_speed_mps2(speed, prev, dt_s) if dt_s > 0 else math.nan
        rms = sample.current_rms_a if v[_INDEX[CURRENT]] == v[_INDEX[CURRENT]] else math.nan
        return TickInputs(
            speed_kmh=speed,
            accel_mps2=accel,
            pedal_pct=v[_INDEX["accel_pedal_pct"]],
            current_a=v[_INDEX[CURRENT]],
            current_rms_a=rms,
            voltage_v=v[_INDEX["voltage_v"]],
            soc_pct=v[_INDEX["soc_pct"]],
            temp_c=v[_INDEX["temp_c"]],
            ambient_c=v[_INDEX["ambient_c"]],
            cooling_w=cooling if (cooling := v[_INDEX[COOLING_INPUT]]) == cooling else 0.0,
            plan=self._plan(*(v[_INDEX[n]] for n in PLAN_INPUTS)),
        )

    def _plan(self, start_in_s: float, duration_s: float, current_a: float) -> ChargePlan | None:
        """The announced charge, if one is (its start sent); one that cannot be a charge is
        counted and dropped."""
        if start_in_s != start_in_s:
            return None
        try:
            plan = ChargePlan(start_in_s, duration_s, current_a)
        except ChargePlanError as exc:
            self.counters.plans_rejected += 1
            self.counters.last_plan_error = str(exc)
            return None
        self.counters.plan_ticks += 1
        return plan

    def tick(
        self,
        sample: Sample,
        dt_s: float = 1.0,
        forecast: bool = True,
        cooling_w: float | None = None,
        plan: ChargePlan | None = None,
    ) -> TickResult:
        """Run one tick; `forecast=False` only advances the state (catching up).

        `cooling_w` is the heat an active cooler (the chiller) took out of the pack over the
        tick (W); None: the sample's `cooling_w` input (0 where it is not mapped or is
        stale). The estimator's model removes it, so its temperature and learned factors
        stay right. The forecasts leave it out: they say what the pack does if the cooler
        stops, which is what the advisor sizes its cooling power against (crediting
        what the cooler's coolant still delivers, `PrecoolSettings.cooler_tau_s`).
        `plan` is a charge the vehicle's timetable announces (`ChargePlan`, relative to
        this tick); None: the sample's plan inputs (none where they are not sent). The
        heat-average forecast heats at its rate over the seconds of it it covers.
        """
        t0 = time.perf_counter()
        self._tick += 1
        self.counters.ticks += 1
        if not sample.valid.any():
            self.counters.stale_ticks += 1
        x = self.inputs(sample, dt_s)
        if cooling_w is None:
            cooling_w = x.cooling_w
        else:
            x = replace(x, cooling_w=float(cooling_w))
        if plan is None:
            plan = x.plan
        else:
            x = replace(x, plan=plan)
        est = self.estimator.step(
            dt_s,
            x.current_a,
            x.current_rms_a,
            x.voltage_v,
            x.temp_c,
            x.soc_pct,
            x.ambient_c,
            cooling_w,
        )
        temp_now = est.temp_c if est.initialised else x.temp_c
        soc = est.soc if est.initialised else x.soc_pct / 100.0
        if est.initialised:
            self.excursions.add(est.soc, est.temp_c, abs(x.current_a) / self.config.pack.parallel)
        self.history.push(
            x.current_a, x.voltage_v, x.speed_kmh, x.accel_mps2, soc, x.pedal_pct,
            x.ambient_c, temp_now,
        )  # fmt: skip
        self.tracker.update(x.accel_mps2)
        forecasts: dict[str, Forecast] = {}
        advice = None
        if forecast and est.initialised:
            style = self.tracker.snapshot()
            state = self._tecm_state(x.current_a) if self.forecaster.needs_tecm_state else None
            gain = 1.0 if plan is None else self._plan_heat_gain(est)  # (unused without one)
            for scenario in self.config.scenarios:
                try:
                    forecasts[scenario] = self.forecaster.forecast(
                        self.history, est.temp_c, scenario, self.config.horizon_s,
                        style=style, tecm_state=state, plan=plan, plan_heat_gain=gain,
                    )  # fmt: skip
                except ForecastError:
                    self.counters.forecast_errors += 1
            main = forecasts.get(self.config.advice_scenario)
            if main is not None and plan is not None:
                main = self._looking_to_the_plans_end(main, est, style, plan, gain)
            if main is not None:
                advice = self.advisor.update(
                    main.temps_c,
                    float(self._tick),
                    main.start_temp_c,
                    est.temp_sigma_k,
                    cooling_w,
                )
        return TickResult(self._tick, x, est, forecasts, advice, time.perf_counter() - t0)

    def _looking_to_the_plans_end(
        self, main: Forecast, est: Estimate, style: StyleState, plan: ChargePlan, gain: float
    ) -> Forecast:
        """The advised forecast, made again out to the announced charge's end when that lies
        beyond the horizon (at most `PLAN_LOOKAHEAD_S`): the advice then sees a charge's
        heat as early as it is announced, and can cool ahead of it with less power. The
        length is rounded up to whole minutes: the advisor keeps a few arrays per forecast
        length, and a length counted down by the second would grow them without bound."""
        end_s = min(60 * math.ceil(plan.end_in_s / 60.0), PLAN_LOOKAHEAD_S)
        if end_s <= main.horizon_s or self.config.advice_scenario != "heat-average":
            return main
        try:
            return self.forecaster.forecast(
                self.history, est.temp_c, "heat-average", end_s, style=style, plan=plan,
                plan_heat_gain=gain,
            )  # fmt: skip
        except ForecastError:
            return main

    def _plan_heat_gain(self, est: Estimate) -> float:
        """What the estimator learned of this cell's heat against the cell file (its heat
        factor times its resistance factor: a charge's heat is mostly I^2 R), for the cell
        file's heat of a planned charge."""
        return HeatFactors.of(est.r_scale, est.heat_scale, est.cooling_scale).heat_gain

    def _tecm_state(self, pack_current_a: float) -> TecmState:
        """The estimator's TECM state now, for a forecaster that steps the TECM forward."""
        est = self.estimator.estimate
        current = (
            pack_current_a / self.config.pack.parallel if pack_current_a == pack_current_a else 0.0
        )
        return TecmState(est.soc, est.u_rc1_v, est.u_rc2_v, est.temp_c + KELVIN, float(current))

    # ------------------------------------------------------------------ health

    def health(self) -> dict[str, Any]:
        """The pipeline's part of the health payload: stale inputs per tick, the estimator,
        forecast errors, pre-cool switches, excursions beyond the cell's grid."""
        est = self.estimator.estimate
        return {
            "stale_ticks": dict(self.counters.inputs_stale),
            "estimator": {
                "initialised": est.initialised,
                "resets": est.resets,
                "r_scale": json_number(est.r_scale, 5),
                "cooling_scale": json_number(est.cooling_scale, 5),
                "heat_scale": json_number(est.heat_scale, 5),
                "consistency": _consistency_json(self.estimator.trust.summary()),
                "counters": dict(self.estimator.counters),
            },
            "forecast_errors": self.counters.forecast_errors,
            "charge_plans": {
                "ticks": self.counters.plan_ticks,
                "rejected": self.counters.plans_rejected,
                "last_error": self.counters.last_plan_error or None,
            },
            **self.advisor.counters(),
            "grid_excursions": self.excursions.to_dict(),
        }

    # ------------------------------------------------------------------ persistence

    def state(self) -> dict[str, Any]:
        """What a restart resumes (plain JSON types)."""
        return {
            "tick": self._tick,
            "estimator": self.estimator.to_dict(),
            "history": self.history.to_dict(),
            "advisor": self.advisor.to_dict(),
            "grid_excursions": self.excursions.to_dict(),
            "prev_speed_kmh": None if math.isnan(self._prev_speed_kmh) else self._prev_speed_kmh,
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Resume from `state()`; raises ValueError/KeyError/TypeError if it does not fit."""
        estimator = Estimator.from_dict(state["estimator"], self.tecm)
        history = InputHistory.from_dict(state["history"])
        excursions = GridExcursions.from_dict(state.get("grid_excursions") or {}, self.cell)
        self.estimator, self.history, self.excursions = estimator, history, excursions
        self.advisor.restore(state.get("advisor", {}))
        prev = state.get("prev_speed_kmh")
        self._prev_speed_kmh = math.nan if prev is None else float(prev)
        self._tick = int(state.get("tick", 0))


def _consistency_json(summary: dict[str, Any]) -> dict[str, Any]:
    """The estimator's consistency report (`ModelTrust.summary`) as JSON (NaN as null)."""
    last = summary["last_widening"]
    return {
        **summary,
        "temp_nis_mean": json_number(summary["temp_nis_mean"], 3),
        "last_widening": None
        if last is None
        else {k: (v if isinstance(v, str) else json_number(v, 6)) for k, v in last.items()},
    }
