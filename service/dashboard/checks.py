"""Vet a payload before the dashboard keeps it: the fields it uses, of the types the schemas
in docs/schemas/ give them. A payload that fails is `RejectedError` (the reason says which
field), never half-kept; the page shows only numbers that passed here.
"""

from __future__ import annotations

import math
import re
from typing import Any

KINDS = ("estimate", "forecast", "precool", "health")
MAX_ID_CHARS = 64
MAX_HORIZON = 3600  # forecast samples kept per scenario
MAX_SCENARIOS = 8
_KEY = re.compile(r"^vehicle/([^/]+)/bms/thermal/([^/]+)$")


class RejectedError(ValueError):
    """A payload (or its key) the dashboard does not keep; str() is the reason."""


def split_key(key: str) -> tuple[str, str]:
    """(vehicle id, kind) of `vehicle/{id}/bms/thermal/{kind}`."""
    match = _KEY.match(key)
    if match is None:
        raise RejectedError("key is not vehicle/{id}/bms/thermal/{kind}")
    vehicle, kind = match.groups()
    if kind not in KINDS:
        raise RejectedError(f"unknown kind {kind[:20]!r}")
    if len(vehicle) > MAX_ID_CHARS or not vehicle.isprintable():
        raise RejectedError("vehicle id too long or not printable")
    return vehicle, kind


def finite(x: Any, name: str) -> float:
    """x as a float if it is a finite number (bool is not one)."""
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        raise RejectedError(f"{name} is not a finite number")
    return float(x)


def number(p: dict[str, Any], name: str, *, null: bool = False) -> float | None:
    """p[name], a finite number; None only where `null` allows it."""
    x = p.get(name)
    return None if x is None and null else finite(x, name)


def integer(p: dict[str, Any], name: str, *, null: bool = False) -> int | None:
    x = p.get(name)
    if x is None and null:
        return None
    if isinstance(x, bool) or not isinstance(x, int):
        raise RejectedError(f"{name} is not an integer")
    return x


def flag(p: dict[str, Any], name: str) -> bool:
    x = p.get(name)
    if not isinstance(x, bool):
        raise RejectedError(f"{name} is not true or false")
    return x


def _head(p: dict[str, Any], vehicle: str, kind: str) -> dict[str, Any]:
    if p.get("schema") != f"packtherm.{kind}/1":
        raise RejectedError(f"schema is not packtherm.{kind}/1")
    if p.get("vehicle_id") != vehicle:
        raise RejectedError("vehicle_id differs from the key's")
    return {"t": number(p, "timestamp_unix_s"), "tick": integer(p, "tick")}


def estimate(p: dict[str, Any], vehicle: str) -> dict[str, Any]:
    return {
        **_head(p, vehicle, "estimate"),
        "temp_c": number(p, "temp_c", null=True),
        "sigma_k": number(p, "temp_sigma_k", null=True),
        "soc_pct": number(p, "soc_pct", null=True),
        "sensor_c": number(p, "temp_sensor_c", null=True),
        "resets": integer(p, "resets"),
    }


def forecast(p: dict[str, Any], vehicle: str) -> dict[str, Any]:
    scenarios = p.get("scenarios")
    if not isinstance(scenarios, list) or not 1 <= len(scenarios) <= MAX_SCENARIOS:
        raise RejectedError(f"scenarios is not a list of 1-{MAX_SCENARIOS}")
    kept = []
    for s in scenarios:
        if not isinstance(s, dict) or not isinstance(s.get("scenario"), str):
            raise RejectedError("a scenario has no name")
        temps = s.get("temps_c")
        if not isinstance(temps, list) or not 1 <= len(temps) <= MAX_HORIZON:
            raise RejectedError("temps_c is not a list of numbers")
        kept.append(
            {
                "scenario": s["scenario"][:MAX_ID_CHARS],
                "temps_c": [finite(x, "temps_c") for x in temps],
                "peak_c": number(s, "peak_c"),
                "peak_in_s": integer(s, "peak_in_s"),
            }
        )
    return {**_head(p, vehicle, "forecast"), "temp_now_c": number(p, "temp_now_c"),
            "scenarios": kept}  # fmt: skip


def precool(p: dict[str, Any], vehicle: str) -> dict[str, Any]:
    scenario = p.get("scenario")
    if not isinstance(scenario, str):
        raise RejectedError("scenario is not a string")
    return {
        **_head(p, vehicle, "precool"),
        "scenario": scenario[:MAX_ID_CHARS],
        "recommend": flag(p, "recommend"),
        "limit_c": number(p, "limit_c"),
        "lead_time_s": integer(p, "lead_time_s", null=True),
        "cooling_power_w": number(p, "cooling_power_w"),
    }


def health(p: dict[str, Any], vehicle: str) -> dict[str, Any]:
    stale = p.get("stale_inputs")
    if not isinstance(stale, list) or not all(isinstance(s, str) for s in stale):
        raise RejectedError("stale_inputs is not a list of names")
    est = p.get("estimator")
    if not isinstance(est, dict) or not isinstance(est.get("counters"), dict):
        raise RejectedError("estimator.counters is missing")
    counters = est["counters"]
    count = lambda name: integer(counters, name, null=True) or 0  # noqa: E731
    return {
        **_head(p, vehicle, "health"),
        "stale_inputs": [s[:MAX_ID_CHARS] for s in stale[:16]],
        "resets": integer(est, "resets"),
        "repairs": count("spd_repairs") + count("numeric_restarts"),
        "implausible": count("implausible"),
    }


VET = {"estimate": estimate, "forecast": forecast, "precool": precool, "health": health}
