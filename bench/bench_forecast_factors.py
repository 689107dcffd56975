"""The forecast on physics it was not trained on, with and without what the estimator learned.

    python bench/bench_forecast_factors.py [--split test] [--out bench/results/forecast-factors.json]

The estimator test set's drives (tests/data/reference/physics: the slow-kinetics,
fast-kinetics and lean-electrolyte parameterisations' own physics), each replayed by the
service's estimator on the bundled cell file (1 degC sensor, `replay_drive`), which learns
the resistance, heat and cooling factors of the cell it is on. Forecasts of the shipped
NARX from every 10 s (from 60 s on), 120 s ahead, from the true temperature, under the
`oracle` scenario (the true future inputs: the model's own error, not the scenario's) and
`heat-average` (the onboard one): once as shipped, once with the factors the estimator
had learned by then (`HeatFactors.of`: heat x r_scale x heat_scale, hA x cooling_scale).
Skill = 1 - MSE / MSE(persistence) per drive. Target (issue 30): oracle skill >= 0.9 on
every drive that warms 1 K or more.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from packtherm.deploy import DEFAULT_CELL, DEFAULT_MODEL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import read_drive_log
from packtherm.drivers.drive_sets import read_drive
from packtherm.drivers.model_file import load_model
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.estimation import EstimatorConfig
from packtherm.models.estimation.replay import SensorSpec, replay_drive
from packtherm.models.forecast import Forecaster, HeatFactors
from packtherm.models.forecast.evaluation import TruthStart, evaluate_drive, score

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "reference" / "physics"
SCENARIOS = ("oracle", "heat-average")
TARGET_SKILL, WARMS_K = 0.9, 1.0


def run(rec: dict[str, Any], cell, model) -> dict[str, Any]:
    csv = DATA / rec["csv"]
    pack = PackLayout.parse(rec["pack"])
    cooling = float(rec["cooling_w_per_k"])
    drive = read_drive(csv, pack, cooling, rec["split"], rec["name"], rec)
    log = read_drive_log(csv)
    est = replay_drive(
        log, cell, pack, cooling, EstimatorConfig(sensor_step_k=1.0), SensorSpec(1.0)
    )
    tab = est.table
    learned = [
        HeatFactors.of(r, h, c)
        for r, h, c in zip(tab["r_scale_est"], tab["heat_scale_est"], tab["cooling_scale_est"], strict=True)
    ]  # fmt: skip
    forecasters = [
        Forecaster(model, cell, pack, cooling),
        Forecaster("persistence", cell, pack, cooling),
    ]
    start = TruthStart(drive, cell)
    out: dict[str, Any] = {k: rec.get(k) for k in ("physics", "split", "pack", "cooling_w_per_k",
                                                    "ambient_c", "driver", "temp_rise_k")}  # fmt: skip
    for label, factors in (("shipped", None), ("learned", lambda n: learned[n])):
        runs = evaluate_drive(drive, forecasters, SCENARIOS, start, factors=factors)
        s = score([runs], [120])["overall"]
        for sc in SCENARIOS:
            out[f"{label}_{sc}_skill"] = round(s[f"{forecasters[0].name}|{sc}"]["120"]["skill"], 4)
    final = learned[-1]
    out["learned_heat_gain"] = round(final.heat_gain, 4)
    out["learned_cooling_scale"] = round(final.cooling_scale, 4)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--split", default="test")
    ap.add_argument("--out", default=str(ROOT / "bench/results/forecast-factors.json"))
    ap.add_argument("--only", nargs="*", help="drive names")
    args = ap.parse_args()
    manifest = json.loads((DATA / "manifest.json").read_text())
    rows = [
        r
        for r in manifest["drives"]
        if r["split"] == args.split and (not args.only or r["name"] in args.only)
    ]
    cell = load_cell_parameters(bundled(DEFAULT_CELL))
    model = load_model(bundled(DEFAULT_MODEL))
    results = []
    print(
        f"{'drive':<48} {'rise K':>6} {'oracle shipped/learned':>22} {'onboard shipped/learned':>24} {'gain':>6} {'hA x':>6}"
    )
    for rec in rows:
        r = run(rec, cell, model)
        results.append({"name": rec["name"], **r})
        print(f"{rec['name']:<48} {rec['temp_rise_k']:>6.2f} {r['shipped_oracle_skill']:>10.3f}/{r['learned_oracle_skill']:<11.3f}"
              f" {r['shipped_heat-average_skill']:>11.3f}/{r['learned_heat-average_skill']:<12.3f}"
              f" {r['learned_heat_gain']:>6.3f} {r['learned_cooling_scale']:>6.3f}", flush=True)  # fmt: skip
    warm = [r for r in results if r["temp_rise_k"] >= WARMS_K]
    summary = {
        label: {
            "warm_drives": len(warm),
            "oracle_skill_min": min((r[f"{label}_oracle_skill"] for r in warm), default=None),
            "drives_meeting": sum(r[f"{label}_oracle_skill"] >= TARGET_SKILL for r in warm),
        }
        for label in ("shipped", "learned")
    }
    print(json.dumps(summary))
    doc = {"schema": "packtherm.bench-forecast-factors/1", "split": args.split,
           "target": {"oracle_skill_min": TARGET_SKILL, "warms_k": WARMS_K},
           "summary": summary, "drives": results}  # fmt: skip
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
