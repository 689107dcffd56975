"""Closed-loop cooling: the service's pre-cooling against a thermostat and an oracle.

    python bench/bench_cooling.py [--out bench/results/cooling.json] [--markdown]

Hot, high-load drives (issue 30): `packtherm simulate` on the 160S5P bus (deploy/vehicles/
city-bus-160s5p.yaml), the aggressive driver, the bus route twice (15 km), a terminus
charge of 300 s at 2C or 3C, ambient 35, 40 and 45 degC; cached outside the repository
($PACKTHERM_CACHE_DIR/../cooling-drives, else ~/.cache/packtherm/cooling-drives). Each
drive then runs through `packtherm cooling-sim` (start 30 degC, limit 35 degC, the
drive's own ambient) for each of `CASES` (its cooling.json and plots beside the drives,
in cooling-runs/), and per drive and pooled the targets:

- precool kelvin-minutes above the limit <= 0.5 x the thermostat's + 0.05;
- precool chiller energy <= 1.1 x the thermostat's;
- precool kelvin-minutes <= 1.25 x the oracle's + 0.1.

Beside the energy ratio, the same with the cold a precool run left in the pack beyond
the thermostat's end credited (C_pack x (T_end,thermostat - T_end,precool) / COP): a run
that ends cooler has spent energy the next drive would otherwise spend. Not a target,
but it says how much of an energy ratio is the end state. Printed as a table; written with
every figure to the JSON (met or not).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from results_sections.cooling import markdown  # noqa: E402  (docs/cooling.md's tables)

VEHICLE = ROOT / "deploy/vehicles/city-bus-160s5p.yaml"
# (ambient degC, seed, charge C-rate)
DRIVES = [(35, 11, 2), (35, 12, 3), (40, 13, 2), (40, 14, 3), (45, 15, 2), (45, 16, 3)]
# (chiller cooling kW, the service's settings for precool, the sensor's lag s and noise K,
# how long before each terminus charge precool is told of it, s): its defaults at the top
# and the bottom of the 5-10 kW range, at 5 kW with a 0.5 K reserve (the advice's limit
# 34.5), at 8 kW with the estimator bench's realistic sensor; then both sizes on the
# defaults with each charge announced 300 s ahead, as a city bus's timetable knows it
CASES: list[tuple[float, dict[str, Any], float, float, float]] = [
    (8.0, {}, 0.0, 0.02, 0.0), (5.0, {}, 0.0, 0.02, 0.0),
    (5.0, {"precool.limit_c": 34.5}, 0.0, 0.02, 0.0), (8.0, {}, 20.0, 0.1, 0.0),
    (8.0, {}, 0.0, 0.02, 300.0), (5.0, {}, 0.0, 0.02, 300.0),
]  # fmt: skip
TARGETS = {"vs_thermostat_kmin": (0.5, 0.05), "vs_thermostat_energy": 1.1,
           "vs_oracle_kmin": (1.25, 0.1)}  # fmt: skip


def drive_dir() -> Path:
    env = os.environ.get("PACKTHERM_CACHE_DIR")
    base = Path(env).parent if env else Path.home() / ".cache" / "packtherm"
    return base / "cooling-drives"


def make_drives() -> list[Path]:
    """The drive logs, simulated once and cached (simulate is deterministic by its seed)."""
    out = []
    for ambient, seed, rate in DRIVES:
        d = drive_dir() / f"aggr-{ambient}c-s{seed}-chg{rate}"
        if not (d / "drive.csv").is_file():
            cmd = [sys.executable, "-m", "packtherm.service.cli", "simulate", "--driver",
                   "aggressive", "--ambient", str(ambient), "--seed", str(seed), "--charging",
                   "--charge-rate", str(rate), "--route-scale", "2", "--vehicle", str(VEHICLE),
                   "--out", str(d)]  # fmt: skip
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        out.append(d / "drive.csv")
    return out


def judge(c: dict[str, dict[str, Any]], credit_kwh: float | None = None) -> dict[str, Any]:
    """The three targets on one drive's (or the pool's) controller figures; `credit_kwh`,
    if given, is the electric energy the cold precool left in the pack beyond the
    thermostat's end (reported beside the target, not in it)."""
    th, pre, orc = c["thermostat"], c["precool"], c["oracle"]
    k_th, k_pre, k_or = (x["kelvin_minutes_above_limit"] for x in (th, pre, orc))
    a, b = TARGETS["vs_thermostat_kmin"]
    e_ratio = (
        pre["chiller_energy_kwh"] / th["chiller_energy_kwh"] if th["chiller_energy_kwh"] else None
    )
    oa, ob = TARGETS["vs_oracle_kmin"]
    return {
        "kmin_vs_thermostat_met": k_pre <= a * k_th + b,
        "energy_ratio_vs_thermostat": None if e_ratio is None else round(e_ratio, 3),
        "energy_vs_thermostat_met": e_ratio is not None and e_ratio <= TARGETS["vs_thermostat_energy"],
        "kmin_vs_oracle_met": k_pre <= oa * k_or + ob,
        "energy_ratio_end_adjusted": None
        if credit_kwh is None or not th["chiller_energy_kwh"]
        else round((pre["chiller_energy_kwh"] - credit_kwh) / th["chiller_energy_kwh"], 3),
    }  # fmt: skip


def run_case(
    drives: list[Path], chiller_kw: float, settings: dict[str, Any], lag_s: float,
    noise_k: float, notice_s: float, work: Path,
) -> dict[str, Any]:  # fmt: skip
    from packtherm.service.cli import main

    label = f"chiller-{chiller_kw:g}kw" + "".join(f"-{k}={v}" for k, v in settings.items())
    if lag_s or noise_k != 0.02:
        label += f"-sensor-lag{lag_s:g}s-noise{noise_k:g}k"
    if notice_s:
        label += f"-charges-announced{notice_s:g}s"
    out = work / label
    sets = [a for k, v in settings.items() for a in ("--set", f"{k}={v}")]
    argv = ["cooling-sim", *map(str, drives), "--pack", "160S5P", "--start-c", "30",
            "--limit-c", "35", "--chiller-kw", str(chiller_kw), *sets, "--sensor-lag-s",
            str(lag_s), "--sensor-noise-k", str(noise_k), "--charge-notice-s", str(notice_s),
            "--out", str(out)]  # fmt: skip
    if main(argv) != 0:
        raise SystemExit("cooling-sim failed")
    doc = json.loads((out / "cooling.json").read_text())
    rows = []
    pool: dict[str, dict[str, float]] = {}
    credits: list[float] = []
    for d in doc["drives"]:
        c = d["controllers"]
        # the cold a precool run left in the pack beyond the thermostat's end, as electric kWh
        credit = (doc["plant"]["pack_thermal_mass_j_per_k"] * (c["thermostat"]["end_c"] - c["precool"]["end_c"])
                  / doc["chiller"]["cop"] / 3.6e6)  # fmt: skip
        credits.append(credit)
        rows.append({"drive": d["name"], "ambient_c": d["ambient_c"], **judge(c, credit),
                     "controllers": {n: {k: v for k, v in e.items() if k != "start_list"}
                                     for n, e in c.items()}})  # fmt: skip
        for n, e in c.items():
            p = pool.setdefault(n, {"kelvin_minutes_above_limit": 0.0, "chiller_energy_kwh": 0.0})
            p["kelvin_minutes_above_limit"] += e["kelvin_minutes_above_limit"]
            p["chiller_energy_kwh"] += e["chiller_energy_kwh"]
    pre = [s for d in doc["drives"] for s in d["controllers"]["precool"]["start_list"]]
    false = [s for s in pre if not s["came"]]
    return {
        "case": label,
        "chiller_kw": chiller_kw,
        "service_settings": settings,
        "charge_notice_s": notice_s,
        "settings": {k: doc[k] for k in ("pack", "plant", "chiller", "sensor", "start_c", "limit_c")},
        "drives": rows,
        "pooled": {"controllers": pool, **judge(pool, sum(credits))},
        "precool_starts": len(pre),
        "precool_false_starts": len(false),
        "precool_false_start_energy_kwh": round(sum(s["energy_kwh"] for s in false), 4),
        "precool_lead_times_s": [s["forecast_lead_s"] for s in pre if s["came"]],
        "precool_true_lead_times_s": [s["true_lead_s"] for s in pre if s["came"]],
        "drives_meeting_all": sum(
            r["kmin_vs_thermostat_met"] and r["energy_vs_thermostat_met"] and r["kmin_vs_oracle_met"]
            for r in rows
        ),
    }  # fmt: skip


def table(case: dict[str, Any]) -> str:
    lines = [f"{case['case']}: chiller {case['chiller_kw']:g} kW cooling (COP "
             f"{case['settings']['chiller']['cop']:g}), precool settings {case['service_settings'] or 'the defaults'}"
             + (f", charges announced {case['charge_notice_s']:g} s ahead" if case.get("charge_notice_s") else ""),
             f"{'drive':<20} {'K min th/pre/orc':>22} {'kWh th/pre/orc':>20} {'E ratio':>7}  met"
             f"  {'end degC th/pre/orc':>20} {'E ratio end-adj':>15}"]  # fmt: skip
    for r in [*case["drives"], {"drive": "pooled", **case["pooled"]}]:
        c = r["controllers"]
        k = "/".join(
            f"{c[n]['kelvin_minutes_above_limit']:.3f}" for n in ("thermostat", "precool", "oracle")
        )
        e = "/".join(
            f"{c[n]['chiller_energy_kwh']:.3f}" for n in ("thermostat", "precool", "oracle")
        )
        met = "".join(
            "y" if r[m] else "n"
            for m in ("kmin_vs_thermostat_met", "energy_vs_thermostat_met", "kmin_vs_oracle_met")
        )
        ratio = r["energy_ratio_vs_thermostat"]
        end = "/".join(
            f"{c[n]['end_c']:.2f}" for n in ("thermostat", "precool", "oracle") if "end_c" in c[n]
        )
        lines.append(f"{r['drive']:<20} {k:>22} {e:>20} {ratio if ratio is not None else '-':>7}  {met}  {end:>20} {r['energy_ratio_end_adjusted']:>15}")  # fmt: skip
    lines.append(
        f"precool starts {case['precool_starts']}, false {case['precool_false_starts']} "
        f"({case['precool_false_start_energy_kwh']:.4f} kWh); forecast lead times "
        f"{case['precool_lead_times_s']} s (true {case['precool_true_lead_times_s']} s)"
    )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "bench/results/cooling.json"))
    ap.add_argument("--markdown", action="store_true",
                    help="print docs/cooling.md's tables from --out, run nothing")  # fmt: skip
    args = ap.parse_args()
    if args.markdown:
        print(markdown(json.loads(Path(args.out).read_text())))
        return
    drives = make_drives()
    cases = []
    work = drive_dir().parent / "cooling-runs"  # cooling.json and the plots, per chiller size
    for kw, settings, lag_s, noise_k, notice_s in CASES:
        case = run_case(drives, kw, settings, lag_s, noise_k, notice_s, work)
        print(table(case), flush=True)
        cases.append(case)
    doc = {"schema": "packtherm.bench-cooling/1", "targets": TARGETS, "cases": cases}
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
