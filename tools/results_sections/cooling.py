"""bench/bench_cooling.py: closed-loop pre-cooling (`packtherm cooling-sim`) on hot, high-load
drives: the thermostat, the service's own pipeline and advisor, and the oracle on one plant
and chiller (cooling.json). docs/cooling.md quotes the same tables (`bench_cooling.py
--markdown`). Reads only the fields it names."""

from __future__ import annotations

from .fmt import Json, Row, yes

MARKS = ("kmin_vs_thermostat_met", "energy_vs_thermostat_met", "kmin_vs_oracle_met")


def markdown(doc: Json) -> str:
    """Per case: each drive's figures of the three controllers, the targets met."""
    names = ("thermostat", "precool", "oracle")
    out = []
    for c in doc["cases"]:
        sensor = c["settings"]["sensor"]
        how = ", ".join(f"`{k}: {v}`" for k, v in c["service_settings"].items()) or "defaults"
        told = c.get("charge_notice_s") or 0
        told_text = f", each charge announced {told:g} s ahead" if told else ""
        out.append(
            f"**{c['chiller_kw']:g} kW chiller, precool on the service's {how}{told_text}, "
            f"sensor {sensor['step_k']:g} K steps, {sensor['lag_s']:g} s lag, "
            f"{sensor['noise_k']:g} K noise** ({c['drives_meeting_all']} of {len(c['drives'])} "
            "drives meet all three):\n"
        )
        out.append("| drive | K min thermostat / precool / oracle | kWh thermostat / precool / "
                   "oracle | energy ratio (end-adjusted) | end degC th / pre / orc | met: K min "
                   "vs th, energy, K min vs oracle |\n|---|---|---|---|---|---|")  # fmt: skip
        for r in [*c["drives"], {"drive": "pooled", **c["pooled"]}]:
            cc = r["controllers"]
            k = " / ".join(f"{cc[n]['kelvin_minutes_above_limit']:.3f}" for n in names)
            e = " / ".join(f"{cc[n]['chiller_energy_kwh']:.3f}" for n in names)
            end = (
                " / ".join(f"{cc[n]['end_c']:.2f}" for n in names)
                if "end_c" in cc[names[0]]
                else ""
            )
            met = ", ".join("yes" if r[m] else "**no**" for m in MARKS)
            ratio = f"{r['energy_ratio_vs_thermostat']} ({r['energy_ratio_end_adjusted']})"
            out.append(f"| {r['drive']} | {k} | {e} | {ratio} | {end} | {met} |")
        out.append(
            f"\nPrecool starts {c['precool_starts']}, false starts {c['precool_false_starts']} "
            f"({c['precool_false_start_energy_kwh']} kWh); the lead time the forecast gave "
            f"{c['precool_lead_times_s']} s, the crossing without the cooling "
            f"{c['precool_true_lead_times_s']} s after the start.\n"
        )
    return "\n".join(out)


def headline(doc: Json) -> list[Row]:
    """The first case (the service's defaults), and the first with the charges announced:
    drives on which precool meets all three."""
    told = next((c for c in doc["cases"] if c.get("charge_notice_s")), None)
    return [_headline_row(c) for c in (doc["cases"][0], told) if c is not None]


def _headline_row(c: Json) -> Row:
    pooled = c["pooled"]["controllers"]
    k = " / ".join(
        f"{pooled[n]['kelvin_minutes_above_limit']:.3f}"
        for n in ("thermostat", "precool", "oracle")
    )
    n = len(c["drives"])
    told = c.get("charge_notice_s") or 0
    how = f"each terminus charge announced {told:g} s ahead" if told else "service defaults"
    return (f"closed-loop pre-cooling, {c['chiller_kw']:g} kW chiller, {how}, {n} hot "
            "high-load drives: K min above the limit thermostat / precool / oracle (pooled)",
            f"{k}; precool energy {c['pooled']['energy_ratio_vs_thermostat']}x the thermostat's",
            "precool <= 0.5x thermostat's K min + 0.05, <= 1.1x its energy, <= 1.25x oracle's + 0.1",
            f"{c['drives_meeting_all']}/{n} drives, {yes(c['drives_meeting_all'] == n)}")  # fmt: skip
