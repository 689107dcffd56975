"""TECM accuracy against the independent physics cell, on every HPPC protocol variant.

    python bench/bench_accuracy.py [--work DIR] [--variants NAME ...] [--ocv-method M]
                                   [--ocv-test] [--candidate CELL.yaml] [--install-cell]

For each HPPC protocol variant (`packtherm.models.protocols.hppc_variants`: packtherm's own
protocol and other labs' ways of running HPPC; `held-out` is kept out of all tuning and
reported apart):

1. Reference HPPC at 15/25/35/45 C from PyBaMM's DFN (`packtherm reference hppc
   --protocol NAME`, in the variant's thermal chamber: forced air, hA 1-5 W/K), cached;
   with `--ocv-test` also a C/20 pseudo-OCV test at each ambient (`packtherm reference
   ocv`), cached.
2. `packtherm identify` on the four HPPC files (and the OCV tests), timed.
3. The TECM it identified on every reference drive (the bench's drives: the city bus on the
   NEDC at each ambient, 160S20P; an aggressive bus route on a small 160S5P pack where
   cells see ~4-5C, insulated and cooled; a gentle bus route on 160S20P; a 2.2 h round
   trip with a terminus charge on 160S5P; their pack current run through the physics cell
   by `packtherm reference drive`, cached), compared as `packtherm validate` does
   (`models.cell.accuracy.compare`); and the identified OCV against the physics cell's
   own (its electrodes' OCPs at rest), which is where a low-current drive's error lives.

Writes bench/results/accuracy.json (accuracy-ocv-test.json with `--ocv-test`; another
name with `--out`) and prints the per-variant tables, then per drive packtherm's protocol
beside the worst case over the tuned variants and the held-out variant, with the targets
of the protocol-variant issue (cell voltage MAE <= 1.5 mV, RMSE <= 2 mV, max <= 10 mV;
temperature max error <= 0.3 K or 5 % of the rise, whichever is larger), which tighten
those of `models.cell.accuracy` (2 / 3 / 15 mV; `pass_previous` in the JSON).
`--candidate FILE` writes packtherm's protocol's identified cell, with how it was made,
as a candidate for deploy/cells/lfp-20ah.yaml; `--install-cell` installs it there.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import read_drive_log
from packtherm.models.cell.accuracy import (
    PROTOCOL_TARGETS_V,
    VOLTAGE_TARGETS_V,
    compare,
    missed_targets,
)
from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.protocols.hppc_variants import DEFAULT_VARIANT, VARIANTS
from packtherm.service.cli import main as packtherm

ROOT = Path(__file__).resolve().parents[1]
AMBIENTS_C = (15, 25, 35, 45)
BUS, BUS_5P = "city-bus.yaml", "city-bus-160s5p.yaml"


@dataclass(frozen=True)
class Drive:
    """A reference drive: `packtherm simulate` arguments, then `packtherm reference drive`."""

    name: str
    cycle: str
    driver: str
    ambient_c: float
    vehicle: str
    pack: str
    cooling_w_per_k: float
    route_scale: float = 1.0
    charging_s: float = 0.0
    seed: int = 2


DRIVES = (
    *(Drive(f"nedc-{a}c", "nedc", "gentle", a, BUS, "160S20P", 0.0) for a in AMBIENTS_C),
    Drive("bus-160s5p-25c-insulated", "bus-route", "aggressive", 25, BUS_5P, "160S5P", 0.0),
    Drive("bus-160s5p-25c-cooled", "bus-route", "aggressive", 25, BUS_5P, "160S5P", 1.0),
    Drive("bus-160s5p-15c-insulated", "bus-route", "aggressive", 15, BUS_5P, "160S5P", 0.0),
    Drive("bus-160s5p-15c-cooled", "bus-route", "aggressive", 15, BUS_5P, "160S5P", 1.0),
    Drive("bus-160s5p-40c-cooled", "bus-route", "C", 40, BUS_5P, "160S5P", 1.0),
    Drive("bus-160s5p-25c-round-trip", "bus-route", "C", 25, BUS_5P, "160S5P", 0.0,
          route_scale=5.0, charging_s=300.0),
    Drive("bus-160s20p-25c-gentle", "bus-route", "gentle", 25, BUS, "160S20P", 0.0),
)  # fmt: skip
METRICS = (*VOLTAGE_TARGETS_V, "temp_max_abs_k", "temp_rise_k")


def run(*argv: object) -> None:
    rc = packtherm([str(a) for a in argv])
    if rc != 0:
        raise SystemExit(f"packtherm {' '.join(map(str, argv))} failed with {rc}")


def variant_dir(work: Path, name: str) -> Path:
    """packtherm's protocol keeps the bench's original layout (its files at the top)."""
    return work if name == DEFAULT_VARIANT else work / name


def hppc_files(work: Path, name: str) -> list[Path]:
    v = VARIANTS[name]
    d = variant_dir(work, name)
    d.mkdir(parents=True, exist_ok=True)
    files = []
    for a in AMBIENTS_C:
        f = d / f"hppc_{a}c.csv"
        if not f.exists():
            run("reference", "hppc", "--protocol", name, "--ambient", a,
                "--cooling", v.chamber_w_per_k, "--out", f)  # fmt: skip
        files.append(f)
    return files


def ocv_test_files(work: Path, name: str) -> list[Path]:
    cooling = VARIANTS[name].chamber_w_per_k
    files = []
    for a in AMBIENTS_C:
        f = work / (f"ocv_{a}c.csv" if cooling == 3.0 else f"ocv_{a}c_{cooling:g}wk.csv")
        if not f.exists():
            run("reference", "ocv", "--ambient", a, "--cooling", cooling, "--out", f)
        files.append(f)
    return files


def drive_files(work: Path) -> dict[str, Path]:
    out = {}
    for d in DRIVES:
        ref = work / f"ref_{d.name}.csv"
        if not ref.exists():
            sim = work / "sim" / d.name
            extra: list[object] = ["--route-scale", d.route_scale]
            if d.charging_s:
                extra += ["--charging", d.charging_s]
            run("simulate", "--cycle", d.cycle, "--driver", d.driver, "--ambient", d.ambient_c,
                "--soc", 0.9, "--seed", d.seed, "--vehicle", ROOT / "deploy" / "vehicles" / d.vehicle,
                "--cooling", d.cooling_w_per_k, *extra, "--out", sim)  # fmt: skip
            run("reference", "drive", "--from", sim / "drive.csv", "--pack", d.pack,
                "--cooling", d.cooling_w_per_k, "--out", ref)  # fmt: skip
        out[d.name] = ref
    return out


def physics_ocv_v(soc: np.ndarray, temp_c: float) -> np.ndarray:
    """The physics cell's OCV at rest: its electrodes' OCPs (PyBaMM's functions of the
    parameter set, with the entropic terms) at the stoichiometries of each SOC."""
    from packtherm.models.reference import parameters as ref
    from packtherm.models.units import KELVIN, T_REF_K

    pv = ref.parameter_values(temp_c)
    xn, xp = ref.soc_stoichiometries(soc)
    d_t = temp_c + KELVIN - T_REF_K
    u_p = pv["Positive electrode OCP [V]"](xp) + d_t * ref.lfp_entropic_v_per_k(xp)
    u_n = pv["Negative electrode OCP [V]"](xn) + d_t * ref.graphite_entropic_v_per_k(xn)
    return np.asarray(u_p - u_n, dtype=float)


def ocv_errors(cell: CellParameters) -> dict[str, dict[str, float]]:
    """Identified minus physics OCV every 0.5 % SOC, over 0.2-0.95 (where the drives run)
    and over 0.45-0.9 (a drive from SOC 0.9), per tested temperature."""
    soc = np.round(np.arange(0.2, 0.9501, 0.005), 4)
    out = {}
    for temp in AMBIENTS_C:
        err = np.array([cell.ocv_at(float(s), float(temp)) for s in soc]) - physics_ocv_v(soc, temp)
        mid = (soc >= 0.45) & (soc <= 0.9)
        out[f"{temp}c"] = {
            "mean_abs_v": float(np.mean(np.abs(err))),
            "max_abs_v": float(np.max(np.abs(err))),
            "mean_abs_45_90_v": float(np.mean(np.abs(err[mid]))),
            "max_abs_45_90_v": float(np.max(np.abs(err[mid]))),
        }
    return out


def validate(cell_path: Path, drives: dict[str, Path]) -> dict[str, dict]:
    """Metrics of `packtherm validate` per drive (the same `compare`, without its plots)."""
    cell = load_cell_parameters(cell_path)
    out = {}
    for d in DRIVES:
        metrics, _, _ = compare(Tecm(cell, PackLayout.parse(d.pack), d.cooling_w_per_k),
                                read_drive_log(drives[d.name]))  # fmt: skip
        rec = {k: metrics[k] for k in METRICS}
        rec.update(pack=d.pack, cooling_w_per_k=d.cooling_w_per_k, samples=metrics["samples"])
        rec["missed"] = missed_targets(rec, PROTOCOL_TARGETS_V)
        rec["pass"] = not rec["missed"]
        rec["pass_previous"] = not missed_targets(rec)
        out[d.name] = rec
    return out


def identify_variant(work: Path, name: str, args: argparse.Namespace) -> dict:
    d = variant_dir(work, name)
    hppc = hppc_files(work, name)
    ocv_args: list[object] = []
    if args.ocv_test:
        ocv_args = ["--ocv-test", *ocv_test_files(work, name)]
    tag = "accuracy-ocv-test" if args.ocv_test else "accuracy"
    cell = d / f"cell-{tag}.yaml"
    method = ["--ocv-method", args.ocv_method] if args.ocv_method else []
    report_dir = d / f"identify-{tag}"
    t0 = time.perf_counter()
    run("identify", *hppc, *ocv_args, *method, "--out", cell, "--report", report_dir)
    seconds = time.perf_counter() - t0
    report = json.loads((report_dir / "report.json").read_text())
    return {
        "about": VARIANTS[name].about,
        "held_out": VARIANTS[name].held_out,
        "chamber_w_per_k": VARIANTS[name].chamber_w_per_k,
        "cell": str(cell.relative_to(work)),  # the JSON names no machine's paths
        "identify_with_report_s": seconds,  # the command, report plots included
        "identify_timing": report.get("timing", {}),  # identify's own, without the plots
        "protocol_detected": {
            str(Path(k).relative_to(work)): v for k, v in report.get("protocol", {}).items()
        },
        "ocv_method": report.get("ocv", {}).get("method"),
        "ocv_vs_physics": ocv_errors(load_cell_parameters(cell)),
    }


def _row(name: str, r: dict) -> str:
    return (
        f"{name:27s} {r['voltage_mae_v'] * 1e3:6.2f} {r['voltage_rmse_v'] * 1e3:6.2f} "
        f"{r['voltage_max_abs_v'] * 1e3:6.2f} {r['temp_max_abs_k']:7.3f} {r['temp_rise_k']:6.2f}"
        f"  {'yes' if r['pass'] else 'NO'}"
    )


def summary(results: dict[str, dict]) -> dict[str, dict]:
    """Per drive: packtherm's protocol, the worst tuned variant per metric, the held-out."""
    tuned = [n for n, v in results.items() if not v["held_out"]]
    held = [n for n, v in results.items() if v["held_out"]]
    out: dict[str, dict] = {}
    for d in DRIVES:
        rec: dict[str, dict] = {}
        if DEFAULT_VARIANT in results:
            rec[DEFAULT_VARIANT] = results[DEFAULT_VARIANT]["drives"][d.name]
        if tuned:
            worst = {}
            for k in METRICS[:-1]:
                name = max(tuned, key=lambda n, k=k: results[n]["drives"][d.name][k])
                worst[k] = results[name]["drives"][d.name][k]
                worst[f"{k}_variant"] = name
            worst["temp_rise_k"] = results[tuned[0]]["drives"][d.name]["temp_rise_k"]
            worst["pass"] = all(results[n]["drives"][d.name]["pass"] for n in tuned)
            rec["worst_tuned"] = worst
        for n in held:
            rec[n] = results[n]["drives"][d.name]
        out[d.name] = rec
    return out


def print_tables(results: dict[str, dict], summ: dict[str, dict]) -> None:
    head = f"{'drive':27s} {'V MAE':>6s} {'RMSE':>6s} {'V max':>6s} {'T err':>7s} {'rise':>6s}  ok"
    units = f"{'':27s} {'[mV]':>6s} {'[mV]':>6s} {'[mV]':>6s} {'[K]':>7s} {'[K]':>6s}"
    for name, v in results.items():
        timing = v["identify_timing"]
        print(f"\n{name}{' (held out)' if v['held_out'] else ''}: identify "
              f"{timing.get('total_s', float('nan')):.1f} s ({timing.get('processes', '?')} "
              f"processes; {v['identify_with_report_s']:.1f} s with the report's plots), "
              f"OCV {v['ocv_method']}")  # fmt: skip
        print(head)
        print(units)
        for d, r in v["drives"].items():
            print(_row(d, r))
        ocv = v["ocv_vs_physics"]
        print("  OCV - physics OCV, SOC 0.2-0.95 mean|max [mV]: " + ", ".join(
            f"{t} {o['mean_abs_v'] * 1e3:.2f}|{o['max_abs_v'] * 1e3:.2f}" for t, o in ocv.items()
        ))  # fmt: skip
    cols = [
        c for c in (DEFAULT_VARIANT, "worst_tuned", "held-out") if c in next(iter(summ.values()))
    ]
    print("\nper drive, V MAE / RMSE / max [mV], T max err [K]:")
    print(f"{'drive':27s} " + " ".join(f"{c:>31s}" for c in cols))
    for d, rec in summ.items():
        cells = []
        for c in cols:
            r = rec[c]
            cells.append(
                f"{r['voltage_mae_v'] * 1e3:5.2f} {r['voltage_rmse_v'] * 1e3:5.2f} "
                f"{r['voltage_max_abs_v'] * 1e3:6.2f} {r['temp_max_abs_k']:6.3f} "
                f"{'ok' if r['pass'] else 'NO':>3s}"
            )
        print(f"{d:27s} " + " ".join(f"{c:>31s}" for c in cells))


def candidate(cell: Path, target: Path, ocv_test: bool, results_file: Path) -> None:
    """packtherm's protocol's identified cell in the bundled file's form, at `target`."""
    d = yaml.safe_load(cell.read_text())
    d["name"] = "lfp-20ah"
    ident = d.get("metadata", d).get("identification", {})
    if "files" in ident:  # the work directory is this machine's: keep the names only
        ident["files"] = [Path(f).name for f in ident["files"]]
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
    chamber = VARIANTS[DEFAULT_VARIANT].chamber_w_per_k
    d["provenance"] = {
        "command": "python bench/bench_accuracy.py --install-cell"
        + (" --ocv-test" if ocv_test else ""),
        "data": "PyBaMM DFN reference HPPC (packtherm reference hppc)"
        + (" and C/20 OCV tests (packtherm reference ocv)" if ocv_test else "")
        + f" at {', '.join(map(str, AMBIENTS_C))} C, hA {chamber:g} W/K",
        "date": dt.date.today().isoformat(),
        "identified_by": "packtherm identify",
        "validation": str(results_file.relative_to(ROOT))
        if results_file.is_relative_to(ROOT)
        else str(results_file),
    }
    from packtherm.drivers.cell_file import save_cell_parameters

    save_cell_parameters(CellParameters.from_dict(d, origin=str(cell)), target)
    print(f"wrote {target}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "accuracy")
    ap.add_argument("--out", type=Path, help="results JSON (default bench/results/accuracy*.json)")
    ap.add_argument(
        "--variants", nargs="+", choices=tuple(VARIANTS), default=list(VARIANTS),
        help="protocol variants to run (default: all, the held-out one reported apart)",
    )  # fmt: skip
    ap.add_argument("--ocv-method", help="passed to packtherm identify (default: its own)")
    ap.add_argument("--ocv-test", action="store_true", help="identify with C/20 OCV tests too")
    ap.add_argument("--candidate", type=Path, metavar="CELL.yaml",
                    help="write packtherm's protocol's cell here, as the bundled file is")  # fmt: skip
    ap.add_argument("--install-cell", action="store_true",
                    help="write it to deploy/cells/lfp-20ah.yaml")  # fmt: skip
    args = ap.parse_args()
    tag = "accuracy-ocv-test" if args.ocv_test else "accuracy"
    args.out = args.out or ROOT / "bench" / "results" / f"{tag}.json"
    work: Path = args.work
    work.mkdir(parents=True, exist_ok=True)

    drives = drive_files(work)
    results: dict[str, dict] = {}
    for name in args.variants:
        rec = identify_variant(work, name, args)
        rec["drives"] = validate(work / rec["cell"], drives)
        results[name] = rec
    summ = summary(results)
    out = {
        "targets": PROTOCOL_TARGETS_V,
        "targets_previous": VOLTAGE_TARGETS_V,
        "ambients_c": AMBIENTS_C,
        "drives_about": {d.name: dataclasses.asdict(d) for d in DRIVES},
        "variants": results,
        "summary": summ,
    }
    if DEFAULT_VARIANT in results:  # the former layout: packtherm's protocol
        out["cell"] = results[DEFAULT_VARIANT]["cell"]
        out["drives"] = results[DEFAULT_VARIANT]["drives"]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print_tables(results, summ)
    print(f"wrote {args.out}")

    targets = []
    if args.candidate:
        targets.append(args.candidate)
    if args.install_cell:
        targets.append(ROOT / "deploy" / "cells" / "lfp-20ah.yaml")
    for target in targets:
        if DEFAULT_VARIANT not in results:
            raise SystemExit(f"--candidate/--install-cell need the {DEFAULT_VARIANT} variant")
        candidate(work / results[DEFAULT_VARIANT]["cell"], target, args.ocv_test, args.out)
    return 0 if all(r["pass"] for v in results.values() for r in v["drives"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
