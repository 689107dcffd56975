"""The fleet as the page shows it: one table row per vehicle, most urgent first, and each
vehicle's chart series. Plain JSON types; the page formats the numbers and escapes the
text (it sets textContent, never HTML).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

from .fleet import Vehicle

RECENT_RESET_S = 600.0  # an estimator reset this recent shows in the health column


def row(v: Vehicle, now_s: float, stale_after_s: float) -> dict[str, Any]:
    """The table row of one vehicle at wall time `now_s`."""
    est, fc, adv, hl = (v.latest.get(k) for k in ("estimate", "forecast", "precool", "health"))
    heard_ago = max(0.0, now_s - v.heard_s)
    out: dict[str, Any] = {
        "vehicle": v.vehicle_id,
        "stale": heard_ago > stale_after_s or v.alive is False,
        "alive": v.alive,
        "heard_ago_s": round(heard_ago, 1),
        "tick": est["tick"] if est else None,
        "temp_c": est["temp_c"] if est else None,
        "sigma_k": est["sigma_k"] if est else None,
    }
    scenario = _advised_scenario(fc, adv)
    if fc is not None and scenario is not None:
        temps = scenario["temps_c"]
        out.update(
            scenario=scenario["scenario"],
            t60_c=temps[min(60, len(temps)) - 1],
            t120_c=temps[min(120, len(temps)) - 1],
            peak_c=scenario["peak_c"],
            peak_in_s=scenario["peak_in_s"],
            peak_at_unix_s=fc["t"] + scenario["peak_in_s"],
        )
    if adv is not None:
        out.update(recommend=adv["recommend"], lead_time_s=adv["lead_time_s"],
                   cooling_power_w=adv["cooling_power_w"], limit_c=adv["limit_c"])  # fmt: skip
    if hl is not None:
        out.update(stale_inputs=hl["stale_inputs"], resets=hl["resets"],
                   repairs=hl["repairs"], implausible=hl["implausible"])  # fmt: skip
    elif est is not None:
        out["resets"] = est["resets"]
    if est is not None:
        recent = v.reset_t is not None and est["t"] - v.reset_t < RECENT_RESET_S
        out["reset_ago_s"] = round(est["t"] - v.reset_t) if recent else None
    return out


def _advised_scenario(fc: dict[str, Any] | None, adv: dict[str, Any] | None) -> Any:
    """The forecast scenario the advice follows (the first one if it names none of them)."""
    if fc is None:
        return None
    wanted = adv["scenario"] if adv else None
    return next((s for s in fc["scenarios"] if s["scenario"] == wanted), fc["scenarios"][0])


def urgency(r: dict[str, Any]) -> tuple[Any, ...]:
    """Sort key, most urgent first: live before stale, pre-cooling before not, the
    soonest crossing, then the smallest margin between the peak and the limit."""
    lead = r.get("lead_time_s")
    margin = r["limit_c"] - r["peak_c"] if "limit_c" in r and "peak_c" in r else math.inf
    return (r["stale"], not r.get("recommend", False), math.inf if lead is None else lead,
            margin, r["vehicle"])  # fmt: skip


def table(
    vehicles: dict[str, Vehicle], rejected: Counter[str], now_s: float, stale_after_s: float
) -> dict[str, Any]:
    """Every row, most urgent first, and the rejected payloads by reason."""
    rows = sorted((row(v, now_s, stale_after_s) for v in vehicles.values()), key=urgency)
    return {"rows": rows, "rejected": sum(rejected.values()), "rejected_by": dict(rejected)}


def chart(v: Vehicle, after_seq: int = 0) -> dict[str, Any]:
    """One vehicle's chart data: the points and advice newer than `after_seq` (all of the
    kept 30 minutes for 0), the current forecast of every scenario and the limit."""
    fc, adv = v.latest.get("forecast"), v.latest.get("precool")
    return {
        "vehicle": v.vehicle_id,
        "seq": v.seq,
        "points": [p for p in v.points if p[0] > after_seq],
        "advice": [a for a in v.advice if a[0] > after_seq],
        "forecast": None
        if fc is None
        else {
            "t": fc["t"],
            "tick": fc["tick"],
            "scenarios": [
                {"scenario": s["scenario"], "temps_c": s["temps_c"]} for s in fc["scenarios"]
            ],
        },
        "limit_c": adv["limit_c"] if adv else None,
    }
