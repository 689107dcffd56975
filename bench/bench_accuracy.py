"""TECM accuracy against the independent physics cell (the "against physics" check).

    python bench/bench_accuracy.py [--work DIR] [--ocv-test] [--install-cell]

1. Reference HPPC at 15/25/35/45 C from PyBaMM's DFN (`packtherm reference hppc`, in a
   thermal chamber with forced air, hA = 3 W/K, so each run stays within ~1 K of its
   ambient), cached; with `--ocv-test` also a C/20 pseudo-OCV test (discharge, rest,
   charge) at each ambient in the same chamber (`packtherm reference ocv`), cached.
2. `packtherm identify` on the four HPPC files (and the OCV tests) -> cell.yaml.
3. Drives: the city bus on the NEDC at each ambient (160S20P, mild), and an aggressive
   bus route on a small 160S5P pack where cells see ~4-5C, insulated and cooled; their
   pack current run through the physics cell (`packtherm reference drive`), cached.
4. `packtherm validate` of the identified TECM on every reference drive.

Writes bench/results/accuracy.json (accuracy-ocv-test.json with `--ocv-test`) and prints the per-drive table with the targets:
cell voltage MAE <= 2 mV, RMSE <= 3 mV, max <= 15 mV; temperature max error <= 0.3 K or
5 % of the temperature rise, whichever is larger. `--install-cell` copies the identified
parameters to deploy/cells/lfp-20ah.yaml with how they were made.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

import yaml

from packtherm.models.cell.accuracy import VOLTAGE_TARGETS_V, missed_targets
from packtherm.service.cli import main as packtherm

ROOT = Path(__file__).resolve().parents[1]
AMBIENTS_C = (15, 25, 35, 45)
HPPC_COOLING_W_PER_K = 3.0
CASES = (
    # name, cycle, driver, ambient C, vehicle file, pack, cooling hA per cell W/K
    *((f"nedc-{a}c", "nedc", "gentle", a, "city-bus.yaml", "160S20P", 0.0) for a in AMBIENTS_C),
    ("bus-160s5p-25c-insulated", "bus-route", "aggressive", 25, "city-bus-160s5p.yaml", "160S5P", 0.0),
    ("bus-160s5p-25c-cooled", "bus-route", "aggressive", 25, "city-bus-160s5p.yaml", "160S5P", 1.0),
    ("bus-160s5p-15c-insulated", "bus-route", "aggressive", 15, "city-bus-160s5p.yaml", "160S5P", 0.0),
    ("bus-160s5p-40c-cooled", "bus-route", "C", 40, "city-bus-160s5p.yaml", "160S5P", 1.0),
)  # fmt: skip


def run(*argv: object) -> None:
    rc = packtherm([str(a) for a in argv])
    if rc != 0:
        raise SystemExit(f"packtherm {' '.join(map(str, argv))} failed with {rc}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "accuracy")
    ap.add_argument("--out", type=Path, help="results JSON (default bench/results/accuracy*.json)")
    ap.add_argument("--ocv-test", action="store_true", help="identify with C/20 OCV tests too")
    ap.add_argument("--install-cell", action="store_true")
    args = ap.parse_args()
    variant = "accuracy-ocv-test" if args.ocv_test else "accuracy"
    args.out = args.out or ROOT / "bench" / "results" / f"{variant}.json"
    work: Path = args.work
    work.mkdir(parents=True, exist_ok=True)

    hppc = []
    for a in AMBIENTS_C:
        f = work / f"hppc_{a}c.csv"
        if not f.exists():
            run("reference", "hppc", "--ambient", a, "--cooling", HPPC_COOLING_W_PER_K, "--out", f)
        hppc.append(f)
    ocv_args: list[object] = []
    for a in AMBIENTS_C if args.ocv_test else ():
        f = work / f"ocv_{a}c.csv"
        if not f.exists():
            run("reference", "ocv", "--ambient", a, "--cooling", HPPC_COOLING_W_PER_K, "--out", f)
        ocv_args += ["--ocv-test", f] if not ocv_args else [f]
    cell = work / f"cell-{variant}.yaml"
    run("identify", *hppc, *ocv_args, "--out", cell, "--report", work / f"identify-{variant}")

    groups: dict[tuple[str, float], list[Path]] = {}
    for name, cycle, driver, ambient, vehicle, pack, cooling in CASES:
        sim = work / "sim" / name
        ref = work / f"ref_{name}.csv"
        if not ref.exists():
            run("simulate", "--cycle", cycle, "--driver", driver, "--ambient", ambient,
                "--soc", 0.9, "--seed", 2, "--vehicle", ROOT / "deploy" / "vehicles" / vehicle,
                "--cooling", cooling, "--out", sim)  # fmt: skip
            run("reference", "drive", "--from", sim / "drive.csv", "--pack", pack,
                "--cooling", cooling, "--out", ref)  # fmt: skip
        groups.setdefault((pack, cooling), []).append(ref)

    results: dict[str, dict] = {}
    for (pack, cooling), refs in groups.items():
        out = work / f"validate_{pack}_{cooling:g}"
        run("validate", *refs, "--cell", cell, "--pack", pack, "--cooling", cooling, "--out", out)
        report = json.loads((out / "report.json").read_text())
        for rec in report["files"]:
            name = Path(rec["file"]).stem.removeprefix("ref_")
            results[name] = {
                k: rec[k] for k in (*VOLTAGE_TARGETS_V, "temp_max_abs_k", "temp_rise_k")
            }
            results[name]["pack"] = pack
            results[name]["cooling_w_per_k"] = cooling
            results[name]["pass"] = not missed_targets(rec)

    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"cell": str(cell), "targets": VOLTAGE_TARGETS_V, "drives": results}, indent=2)
        + "\n"
    )
    print(
        f"{'drive':26s} {'V MAE':>7s} {'V RMSE':>7s} {'V max':>7s} {'T max err':>9s} {'T rise':>7s}  ok"
    )
    print(f"{'':26s} {'[mV]':>7s} {'[mV]':>7s} {'[mV]':>7s} {'[K]':>9s} {'[K]':>7s}")
    for name, r in results.items():
        print(
            f"{name:26s} {r['voltage_mae_v'] * 1e3:7.2f} {r['voltage_rmse_v'] * 1e3:7.2f} "
            f"{r['voltage_max_abs_v'] * 1e3:7.2f} {r['temp_max_abs_k']:9.3f} {r['temp_rise_k']:7.2f}"
            f"  {'yes' if r['pass'] else 'NO'}"
        )
    print(f"wrote {args.out}")

    if args.install_cell:
        d = yaml.safe_load(cell.read_text())
        d["name"] = "lfp-20ah"
        d["sources"] = {
            "capacity_ah, tables, butler_volmer, ocv": "identified by packtherm identify from "
            "reference HPPC tests of the physics cell (packtherm.models.reference.dfn: PyBaMM "
            "DFN, Prada et al. 2013 J. Electrochem. Soc. 160 A616 LFP/graphite scaled to 20 Ah, "
            "Arrhenius and entropic terms as cited there)",
            "mass_kg, specific_heat_j_per_kgk, voltage_min_v, voltage_max_v, nominal_voltage_v": (
                "paper Table 1 (20 Ah LiFePO4 cell, 654 g, 1060 J/kg/K, 2.50-3.65 V)"
            ),
            "previous set": "a representative literature set, tools/make_lfp_20ah.py",
        }
        d["provenance"] = {
            "command": "python bench/bench_accuracy.py --install-cell"
            + (" --ocv-test" if args.ocv_test else ""),
            "data": "PyBaMM DFN reference HPPC (packtherm reference hppc)"
            + (" and C/20 OCV tests (packtherm reference ocv)" if args.ocv_test else "")
            + f" at {', '.join(map(str, AMBIENTS_C))} C, hA {HPPC_COOLING_W_PER_K} W/K",
            "date": dt.date.today().isoformat(),
            "identified_by": "packtherm identify",
            "validation": f"bench/results/{variant}.json",
        }
        target = ROOT / "deploy" / "cells" / "lfp-20ah.yaml"
        from packtherm.models.cell.params import CellParameters, save_cell_parameters

        save_cell_parameters(CellParameters.from_dict(d, origin=str(cell)), target)
        print(f"installed {target}")
    return 0 if all(r["pass"] for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
