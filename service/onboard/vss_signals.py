"""packtherm's payloads as COVESA VSS signals: the estimate and the pre-cool advice as the
VSS 6.0 signals they are, and the forecast, the estimate's sigma and the learned factors
as the overlay deploy/vss/packtherm.vspec adds. `SIGNALS` is the mapping (docs/vss.md's
table is checked against it); `VssMapper` turns each payload into {VSS path: value}.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

TB = "Vehicle.Powertrain.TractionBattery"
BC = f"{TB}.BatteryConditioning"
DRIVING_PREPARATION = "DRIVING_PREPARATION"
INACTIVE = "INACTIVE"


@dataclass(frozen=True)
class Signal:
    path: str
    datatype: str  # VSS datatype
    unit: str  # VSS unit, "" for none
    source: str  # where the value comes from
    overlay: bool = False  # defined by deploy/vss/packtherm.vspec, not by VSS 6.0


SIGNALS = (
    Signal(f"{TB}.Temperature.Average", "float", "Celsius", "estimate.temp_c"),
    Signal(f"{TB}.StateOfCharge.Current", "float", "percent", "estimate.soc_pct"),
    Signal(f"{TB}.Temperature.AverageSigma", "float", "Celsius", "estimate.temp_sigma_k", True),
    Signal(f"{TB}.ThermalModel.ResistanceFactor", "float", "ratio", "estimate.r_scale", True),
    Signal(f"{TB}.ThermalModel.CoolingFactor", "float", "ratio", "estimate.cooling_scale", True),
    Signal(
        f"{TB}.TemperatureForecast.Scenario", "string", "", "forecast: the advice's scenario", True
    ),
    Signal(f"{TB}.TemperatureForecast.In60s", "float", "Celsius", "forecast temps_c[59]", True),
    Signal(f"{TB}.TemperatureForecast.In120s", "float", "Celsius", "forecast temps_c[119]", True),
    Signal(f"{TB}.TemperatureForecast.Peak", "float", "Celsius", "forecast peak_c", True),
    Signal(
        f"{TB}.TemperatureForecast.PeakTime",
        "string",
        "iso8601",
        "forecast timestamp_unix_s + peak_in_s",
        True,
    ),
    Signal(
        f"{BC}.RequestedMode", "string", "", "precool.recommend: DRIVING_PREPARATION, else INACTIVE"
    ),
    Signal(f"{BC}.IsActive", "boolean", "", "precool.recommend"),
    Signal(f"{BC}.IsOngoing", "boolean", "", "precool.recommend and cooling_power_w > 0"),
    Signal(
        f"{BC}.StartTime",
        "string",
        "iso8601",
        "while recommended: when the recommendation turned on",
    ),
    Signal(
        f"{BC}.TargetTime",
        "string",
        "iso8601",
        "while recommended: timestamp + lead_time_s (+ peak_in_s if already above the limit)",
    ),
    Signal(f"{BC}.TargetTemperature", "float", "Celsius", "precool.limit_c"),
    Signal(f"{BC}.RequestedCoolingPower", "float", "W", "precool.cooling_power_w", True),
)
BY_PATH = {s.path: s for s in SIGNALS}


def iso8601(unix_s: float) -> str:
    """ISO 8601 in UTC to the second, as VSS's StartTime/TargetTime want it."""
    return dt.datetime.fromtimestamp(round(unix_s), dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _set(out: dict[str, Any], path: str, value: Any) -> None:
    if value is not None:
        out[path] = value


class VssMapper:
    """Payloads in, VSS values out; remembers the advice's scenario and when the current
    recommendation turned on (StartTime)."""

    def __init__(self) -> None:
        self.scenario: str | None = None
        self.on_since_s: float | None = None

    def values(self, kind: str, p: dict[str, Any]) -> dict[str, Any]:
        """{VSS path: value} of one payload (nothing for health, or an unknown number)."""
        out: dict[str, Any] = {}
        if kind == "estimate" and p.get("initialised"):
            for path, name in (("Temperature.Average", "temp_c"), ("StateOfCharge.Current", "soc_pct"),
                               ("Temperature.AverageSigma", "temp_sigma_k"),
                               ("ThermalModel.ResistanceFactor", "r_scale"),
                               ("ThermalModel.CoolingFactor", "cooling_scale")):  # fmt: skip
                _set(out, f"{TB}.{path}", p.get(name))
        elif kind == "forecast" and p.get("scenarios"):
            s = next((s for s in p["scenarios"] if s["scenario"] == self.scenario),
                     p["scenarios"][0])  # fmt: skip
            temps = s["temps_c"]
            out[f"{TB}.TemperatureForecast.Scenario"] = s["scenario"]
            out[f"{TB}.TemperatureForecast.In60s"] = temps[min(60, len(temps)) - 1]
            out[f"{TB}.TemperatureForecast.In120s"] = temps[min(120, len(temps)) - 1]
            out[f"{TB}.TemperatureForecast.Peak"] = s["peak_c"]
            out[f"{TB}.TemperatureForecast.PeakTime"] = iso8601(
                p["timestamp_unix_s"] + s["peak_in_s"]
            )
        elif kind == "precool":
            out.update(self._advice(p))
        return out

    def _advice(self, p: dict[str, Any]) -> dict[str, Any]:
        self.scenario = p["scenario"]
        now, on = p["timestamp_unix_s"], bool(p["recommend"])
        if not on:
            self.on_since_s = None
        elif self.on_since_s is None:
            self.on_since_s = now
        out: dict[str, Any] = {
            f"{BC}.RequestedMode": DRIVING_PREPARATION if on else INACTIVE,
            f"{BC}.IsActive": on,
            f"{BC}.IsOngoing": on and p["cooling_power_w"] > 0,
            f"{BC}.TargetTemperature": p["limit_c"],
            f"{BC}.RequestedCoolingPower": p["cooling_power_w"],
        }
        if on:
            lead = p["lead_time_s"] if p["lead_time_s"] is not None else p["peak_in_s"]
            out[f"{BC}.StartTime"] = iso8601(self.on_since_s)  # type: ignore[arg-type]
            out[f"{BC}.TargetTime"] = iso8601(now + lead)
        return out
