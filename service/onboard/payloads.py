"""The JSON payloads the service publishes, one builder per kind (schemas in docs/schemas/).

Every payload carries `schema` (`packtherm.<kind>/1`), the `vehicle_id`, a UNIX
timestamp `timestamp_unix_s` and the service's `tick`; field names carry their units.
Temperatures are degC, times s, powers W (pack). JSON has no NaN: an unknown number is
null.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from packtherm.models.estimation import Estimate
from packtherm.models.forecast import Forecast
from packtherm.models.forecast.charge_plan import ChargePlan
from packtherm.models.forecast.precool import Advice
from packtherm.models.numbers import json_number
from packtherm.service.onboard.pipeline import TickInputs

VERSION = 1


def schema_of(kind: str) -> str:
    return f"packtherm.{kind}/{VERSION}"


def _head(kind: str, vehicle_id: str, now_unix_s: float, tick: int) -> dict[str, Any]:
    return {
        "schema": schema_of(kind),
        "vehicle_id": vehicle_id,
        "timestamp_unix_s": round(now_unix_s, 3),
        "tick": tick,
    }


def estimate_payload(
    vehicle_id: str, now_unix_s: float, tick: int, est: Estimate, x: TickInputs
) -> dict[str, Any]:
    return {
        **_head("estimate", vehicle_id, now_unix_s, tick),
        "initialised": est.initialised,
        "temp_c": json_number(est.temp_c),
        "temp_sigma_k": json_number(est.temp_sigma_k, 5),
        "soc_pct": json_number(100.0 * est.soc, 3),
        "soc_sigma_pct": json_number(100.0 * est.soc_sigma, 3),
        "r_scale": json_number(est.r_scale, 5),
        "cooling_scale": json_number(est.cooling_scale, 5),
        "heat_scale": json_number(est.heat_scale, 5),
        "consistency_nis": json_number(est.consistency_nis, 3),
        "model_distrusted": est.model_distrusted,
        "temp_sensor_c": json_number(x.temp_c, 3),
        "current_a": json_number(x.current_a, 2),
        "voltage_v": json_number(x.voltage_v, 2),
        "ambient_c": json_number(x.ambient_c, 3),
        "cooling_w": json_number(x.cooling_w, 1),
        "innovations": {k: json_number(v, 6) for k, v in est.innovations.items()},
        "input_ages_s": {k: json_number(v, 1) for k, v in est.ages_s.items()},
        "resets": est.resets,
    }


def forecast_payload(
    vehicle_id: str,
    now_unix_s: float,
    tick: int,
    temp_now_c: float,
    forecasts: Mapping[str, Forecast],
    plan: ChargePlan | None = None,
) -> dict[str, Any]:
    """`plan`: the announced charge the forecasts include (null if none)."""
    items = []
    for scenario, f in forecasts.items():
        items.append(
            {
                "scenario": scenario,
                "model": f.model,
                "temps_c": f.temps_c.round(4).tolist(),  # np.round without its wrapper
                "peak_c": round(f.peak_c, 4),
                "peak_in_s": f.peak_in_s,
            }
        )
    horizon = max((f.horizon_s for f in forecasts.values()), default=0)
    return {
        **_head("forecast", vehicle_id, now_unix_s, tick),
        "temp_now_c": json_number(temp_now_c),
        "step_s": 1,
        "horizon_s": horizon,
        "scenarios": items,
        "charge_plan": None
        if plan is None
        else {
            "start_in_s": round(plan.start_in_s, 1),
            "duration_s": round(plan.duration_s, 1),
            "current_a": round(plan.current_a, 2),
        },
    }


def precool_payload(
    vehicle_id: str, now_unix_s: float, tick: int, advice: Advice, scenario: str, switches: int
) -> dict[str, Any]:
    return {
        **_head("precool", vehicle_id, now_unix_s, tick),
        "scenario": scenario,
        **advice.to_dict(),
        "switches": switches,
    }


def health_payload(
    vehicle_id: str, now_unix_s: float, tick: int, body: dict[str, Any]
) -> dict[str, Any]:
    return {**_head("health", vehicle_id, now_unix_s, tick), **body}
