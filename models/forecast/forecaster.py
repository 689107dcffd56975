"""`Forecaster`: one forecaster (a NARX model or a baseline) on the live input history.

    fc = Forecaster(model, cell, PackLayout(160, 5), cooling_w_per_k=1.0)
    f = fc.forecast(history, temp_now_c=estimate.temp_c, scenario="heat-average")
    f.temps_c, f.peak_c, f.peak_in_s, f.model, f.scenario

`model` is a `NarxModel` (reported as narx-temperature or narx-heat) or one of
`BASELINES`: `tecm-forward`, `persistence`, `trend`. Every forecast starts from the
temperature it is given (the estimator's estimate); TECM-forward also needs the TECM's
electrical state (SOC, U_RC1, U_RC2), which the caller passes to `forecast`
(`needs_tecm_state` says whether to); without it it assumes a rested cell at the
history's SOC.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.style.tracker import StyleState
from packtherm.models.units import KELVIN

from . import baselines
from .channels import CHANNELS, I_AMBIENT, I_CURRENT, I_SOC, FeatureContext, feature_matrix
from .charge_plan import ChargePlan
from .closed_loop import run_one
from .history import I_TEMP, InputHistory
from .network import NarxModel, regressors
from .scenarios import ScenarioError, ScenarioInputs, ScenarioSettings, build_scenario
from .thermal import integrate_heat

BASELINES = ("tecm-forward", "persistence", "trend")


@dataclass(frozen=True)
class HeatFactors:
    """What the estimator learned of this cell against the cell file, for a heat-form
    forecast: `heat_gain` multiplies the model's heat (the estimator's heat factor times
    its resistance factor: the irreversible heat, most of a loaded pack's, goes with the
    resistance), `cooling_scale` the cooling hA."""

    heat_gain: float = 1.0
    cooling_scale: float = 1.0

    @classmethod
    def of(cls, r_scale: float, heat_scale: float, cooling_scale: float) -> HeatFactors:
        """From an `Estimate`'s factors (NaN or not positive: 1)."""
        ok = lambda v: v if v == v and v > 0 else 1.0  # noqa: E731
        return cls(ok(r_scale) * ok(heat_scale), ok(cooling_scale))


class ForecastError(ValueError):
    """A forecast cannot be made (no history yet, unknown scenario or model)."""


@dataclass(frozen=True)
class Forecast:
    """One forecast: H one-second temperatures after now, and what made them."""

    scenario: str
    model: str
    temps_c: NDArray[np.float64]
    peak_c: float
    peak_in_s: int  # seconds from now to the peak (1..H)
    compute_s: float
    start_temp_c: float
    members: int = 1
    aggressive_factor: float | None = None

    @property
    def horizon_s(self) -> int:
        return len(self.temps_c)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form (the forecast payload's body)."""
        return {
            "model": self.model,
            "scenario": self.scenario,
            "horizon_s": self.horizon_s,
            "start_temp_c": self.start_temp_c,
            "temps_c": [round(float(t), 4) for t in self.temps_c],
            "peak_c": self.peak_c,
            "peak_in_s": self.peak_in_s,
            "compute_s": self.compute_s,
        }


class Forecaster:
    """Forecasts with one model for one vehicle (cell, pack layout, cooling hA per cell)."""

    def __init__(
        self,
        model: NarxModel | str,
        cell: CellParameters,
        pack: PackLayout,
        cooling_w_per_k: float = 0.0,
        *,
        settings: ScenarioSettings | None = None,
        trend_window_s: int = 60,
        label: str | None = None,
    ) -> None:
        if isinstance(model, str) and model not in BASELINES:
            raise ForecastError(f"unknown forecaster {model!r} (a NARX model or {BASELINES})")
        self.model = model
        self.cell = cell
        self.pack = pack
        self.cooling_w_per_k = float(cooling_w_per_k)
        self.settings = settings or ScenarioSettings()
        self.trend_window_s = trend_window_s
        self.label = label
        self.ctx = FeatureContext(pack, self.cooling_w_per_k)
        self._tecm = (
            baselines.TecmForward(cell, pack, cooling_w_per_k) if model == "tecm-forward" else None
        )
        self._plan_tecm = Tecm(cell, pack, cooling_w_per_k)  # a planned charge's heat
        # a heat-form NARX and TECM-forward hold heat-average's mean heat: no replays needed
        heat_only = model == "tecm-forward" or (
            isinstance(model, NarxModel) and model.spec.form == "heat"
        )
        self._replays = not heat_only

    @property
    def needs_tecm_state(self) -> bool:
        """A forecast reads the TECM's electrical state now (TECM-forward)."""
        return self.model == "tecm-forward"

    @property
    def name(self) -> str:
        """The forecaster in reports: the label, or narx-<form> / the baseline's name."""
        if self.label:
            return self.label
        return self.model.name if isinstance(self.model, NarxModel) else self.model

    def history_needed(self, horizon_s: int = 120, scenario: str | None = None) -> int:
        """Ticks of history a forecast reads (an `InputHistory` should hold at least this)."""
        lag = 0
        if isinstance(self.model, NarxModel):
            lag = max(self.model.spec.max_input_delay, self.model.spec.max_feedback_delay)
        need = self.settings.history_needed(horizon_s, scenario)
        if scenario is None or self.model == "trend":
            need = max(need, self.trend_window_s + 1)
        return need + lag + 1

    def forecast(
        self,
        history: InputHistory,
        temp_now_c: float,
        scenario: str = "heat-average",
        horizon_s: int = 120,
        *,
        style: StyleState | None = None,
        oracle: NDArray[np.float64] | None = None,
        tecm_state: TecmState | None = None,
        factors: HeatFactors | None = None,
        plan: ChargePlan | None = None,
        plan_heat_gain: float = 1.0,
    ) -> Forecast:
        """Forecast the next `horizon_s` seconds from `temp_now_c` (degC) under `scenario`.

        `style` is the live style tracker's snapshot (aggressive scenario), `oracle` the
        true future raw block (H, len(CHANNELS)) for evaluation, `tecm_state` the TECM
        state now (TECM-forward; `needs_tecm_state`), `factors` what the estimator learned
        of the cell (a heat-form NARX only; the others ignore it), `plan` a charge the
        vehicle's schedule announces (the heat-form NARX's heat-average scenario heats at
        its rate over the steps it covers, the cell file's heat for it times
        `plan_heat_gain`; the others ignore it).
        """
        t0 = time.perf_counter()
        if len(history) == 0:
            raise ForecastError("no input history yet")
        temp_now_c = float(temp_now_c)
        block = history.window(
            self.history_needed(horizon_s, scenario), fill=self._defaults(temp_now_c)
        )
        block[-1, I_TEMP] = temp_now_c
        raw, temps = block[:, : len(CHANNELS)], block[:, I_TEMP]
        sc: ScenarioInputs | None = None
        if self.model == "persistence":
            out = baselines.persistence(temp_now_c, horizon_s)
        elif self.model == "trend":
            out = baselines.trend(temps, temp_now_c, horizon_s, self.trend_window_s)
        else:
            try:
                sc = build_scenario(
                    scenario, raw, horizon_s, self.settings, style, oracle, self._replays
                )
            except ScenarioError as exc:
                raise ForecastError(str(exc)) from None
            if isinstance(self.model, NarxModel):
                out = self._narx(
                    self.model, sc, raw, temps, temp_now_c, factors, plan, plan_heat_gain
                )
            else:
                out = self._tecm_forward(sc, raw, temps, temp_now_c, tecm_state)
        k = int(out.argmax())
        return Forecast(
            scenario=scenario if sc is not None else "-",
            model=self.name,
            temps_c=out,
            peak_c=float(out[k]),
            peak_in_s=k + 1,
            compute_s=time.perf_counter() - t0,
            start_temp_c=temp_now_c,
            members=max(len(sc.members), 1) if sc is not None else 1,
            aggressive_factor=sc.aggressive_factor if sc is not None else None,
        )

    # ------------------------------------------------------------------ models

    def _defaults(self, temp_now_c: float) -> dict[str, float]:
        """Values for channels that had no valid sample yet."""
        return {
            "voltage_v": self.pack.series * self.cell.nominal_voltage_v,
            "soc": 0.5,
            "ambient_c": temp_now_c,
            "temp_c": temp_now_c,
        }

    def _narx(
        self,
        model: NarxModel,
        sc: ScenarioInputs,
        raw: NDArray[np.float64],
        temps: NDArray[np.float64],
        temp_now_c: float,
        factors: HeatFactors | None = None,
        plan: ChargePlan | None = None,
        plan_heat_gain: float = 1.0,
    ) -> NDArray[np.float64]:
        spec = model.spec
        h = sc.members.shape[1]
        gain, cooling = 1.0, self.cooling_w_per_k
        if factors is not None and spec.form == "heat":
            gain, cooling = factors.heat_gain, cooling * factors.cooling_scale
        lag = max(spec.max_input_delay, spec.max_feedback_delay)
        if len(raw) < lag + 1:  # too little history: repeat the oldest tick
            pad = lag + 1 - len(raw)
            raw = np.concatenate([np.repeat(raw[:1], pad, axis=0), raw])
            temps = np.concatenate([np.repeat(temps[:1], pad), temps])
        amb_now = raw[-1, I_AMBIENT]
        if spec.form == "heat" and sc.mean_heat_window_s:
            heat = self.narx_window_heat_w(model, raw, temps, sc.mean_heat_window_s, sc.heat_mask)
            heat_w = np.full(h, heat)
            if plan is not None and (charging := plan.steps(h)).any():
                soc_now = float(raw[-1, I_SOC])
                plan_w = self.planned_charge_heat_w(soc_now, temp_now_c, plan)
                heat_w[charging] = plan_w * plan_heat_gain / gain  # integrate_heat applies gain
            return integrate_heat(
                temp_now_c,
                heat_w,
                np.full(h, amb_now),
                cooling,
                spec.thermal_mass_j_per_k,  # type: ignore[arg-type]
                heat_gain=gain,
            )
        dmax, p = spec.max_input_delay, spec.max_feedback_delay
        past = raw[len(raw) - dmax :]
        t_past, a_past = temps[-p:], raw[-p:, I_AMBIENT]
        runs = []
        for member in sc.members:
            x_ext = feature_matrix(spec.inputs, np.concatenate([past, member]), self.ctx)
            runs.append(run_one(model, x_ext, t_past, a_past, member[:, I_AMBIENT], cooling, gain))
        return runs[0] if len(runs) == 1 else np.mean(runs, axis=0)

    def planned_charge_heat_w(self, soc: float, temp_now_c: float, plan: ChargePlan) -> float:
        """The cell file's heat (W per cell) while `plan`'s charge runs: one TECM step at its
        current, the RC branches settled to it, at the SOC and temperature of now.

        The cell file, not the NARX: a charge held at a terminus lies outside the driving the
        network learned from, while the TECM's Bernardi heat holds for any current."""
        i_cell = plan.current_a / self.pack.parallel
        r = self.cell.rc_at(soc, temp_now_c, abs(i_cell))[0]
        temp_k = temp_now_c + KELVIN
        settled = TecmState(soc, i_cell * r[1], i_cell * r[2], temp_k, i_cell)
        return self._plan_tecm.step(settled, i_cell, 1.0, temp_k).heat_w

    def narx_window_heat_w(
        self,
        model: NarxModel,
        raw: NDArray[np.float64],
        temps: NDArray[np.float64],
        window_s: int,
        mask: NDArray[np.bool_] | None = None,
    ) -> float:
        """Mean of the heat-form model's one-step heat over the last `window_s` logged ticks
        (those of them `mask`, aligned to the window's end, selects)."""
        spec = model.spec
        lag = max(spec.max_input_delay, spec.max_feedback_delay)
        rows = np.arange(max(lag, len(raw) - window_s), len(raw))
        if mask is not None:
            m = mask[len(mask) - len(rows) :] if len(mask) >= len(rows) else None
            if m is not None and m.any():
                rows = rows[m]
        if not len(rows):
            return 0.0
        first = max(int(rows[0]) - lag, 0)  # features of the rows read, and their lags
        raw, temps, rows = raw[first:], temps[first:], rows - first
        feats = feature_matrix(spec.inputs, raw, self.ctx)
        fb = temps - raw[:, I_AMBIENT] if spec.feedback == "temp_rel_k" else temps
        return float(model.predict_rows(regressors(spec, feats, fb, rows)).mean())

    def _tecm_forward(
        self,
        sc: ScenarioInputs,
        raw: NDArray[np.float64],
        temps: NDArray[np.float64],
        temp_now_c: float,
        tecm_state: TecmState | None,
    ) -> NDArray[np.float64]:
        tf = self._tecm
        assert tf is not None
        h = sc.members.shape[1]
        if sc.mean_heat_window_s:
            w = sc.mean_heat_window_s + 1
            heat = tf.window_heat_w(raw[-w:], temps[-w:], sc.heat_mask)
            return tf.hold_heat(temp_now_c, heat, float(raw[-1, I_AMBIENT]), h)
        state = tecm_state
        if state is None:
            state = TecmState(float(raw[-1, I_SOC]), 0.0, 0.0, temp_now_c + KELVIN)
        state = state._replace(temp_k=temp_now_c + KELVIN)
        current_now = float(raw[-1, I_CURRENT])
        runs = [tf.run(state, current_now, m) for m in sc.members]
        return runs[0] if len(runs) == 1 else np.mean(runs, axis=0)
