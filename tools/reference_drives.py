"""The reference-drive data set: physics-cell drive logs for the Kalman benchmark and NARX.

    python tools/reference_drives.py [--work DIR] [--split train|val|test ...]
                                     [--only NAME ...] [--list] [--jobs N]

What it is. Every drive of `DRIVES` is simulated (`packtherm simulate`: driver, bus and
TECM at 1 Hz) and its pack current replayed through the independent PyBaMM DFN cell
(`packtherm reference drive`); DIR/<name>.csv is that physics drive log (voltage_v,
soc_pct and temp_c are the DFN cell's: the truth), and DIR/manifest.json lists every
drive's recipe with its duration, temperature rise (max - first), peak cell C-rate and the
csv's sha256. The Kalman-estimator benchmark runs on all of it; the NARX forecaster
trains on `train`, selects on `val` and reports on `test`.

How the splits were chosen. Splits are by whole drives, about 70/15/15 % by duration.
Bus routes are drawn from the seed, so the seed is the route: train uses seeds 1-10, val
11-13, test 21-26, and no route of val or test is seen in training. Train spans all six
drivers, ambients 15-45 C (with 20/30/40 between), the 160S5P pack insulated and cooled
(1 W/K per cell), the 160S20P pack, terminus charging on and off, SOC 0.5-0.95 and
route scales 1 and 2. Val and test each hold, for every pack (5P insulated, 5P cooled,
20P), a gentle and an aggressive bus drive at ambients spread over 15-45 C, plus NEDC
drives of both packs. The NEDC is one fixed speed trace (its seed is unused, recorded as
0): its val/test drives hold out only ambient, pack and start-SOC combinations, not the
trace. `check_manifest()` enforces these rules. As built: 45 drives, 27.8 h at 1 Hz;
train 29 drives 19.5 h (70.0 %), val 8 drives 4.2 h (15.3 %), test 8 drives 4.1 h (14.7 %).

How to rebuild. `make training-data` (or the command above with --work DIR; default
out/reference-drives) builds what is missing: a drive whose csv exists and whose recipe is
unchanged is skipped; a changed recipe is rebuilt. PyBaMM results are also cached in
~/.cache/packtherm/reference. Same recipe, same packtherm and PyBaMM, same bytes.

Importable: `DRIVES`, `build(work_dir, names=None) -> list[Path]`, `load_manifest(work_dir)`.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_WORK = ROOT / "out" / "reference-drives"
SPLITS = ("train", "val", "test")
MANIFEST = "manifest.json"
CHARGE_S = 300.0  # terminus opportunity charge, at packtherm simulate's default 2C

# pack class -> (vehicle file, pack, cooling hA per cell W/K)
PACKS = {
    "5p-ins": ("deploy/vehicles/city-bus-160s5p.yaml", "160S5P", 0.0),
    "5p-cool": ("deploy/vehicles/city-bus-160s5p.yaml", "160S5P", 1.0),
    "20p-ins": ("deploy/vehicles/city-bus.yaml", "160S20P", 0.0),
}
_DRIVER_TAG = {"gentle": "gentle", "aggressive": "aggr", "A": "drvA", "B": "drvB",
               "C": "drvC", "D": "drvD"}  # fmt: skip


@dataclass(frozen=True)
class Drive:
    """One reference drive: the arguments of `packtherm simulate` and `reference drive`."""

    name: str
    split: str  # train | val | test
    cycle: str  # bus-route | nedc
    driver: str  # gentle | aggressive | A | B | C | D
    seed: int  # the bus route (and driver noise); unused on the NEDC, recorded as 0
    ambient_c: float
    vehicle: str  # vehicle YAML, relative to the repository root
    pack: str  # 160S5P | 160S20P, must match the vehicle file
    cooling_w_per_k: float  # hA per cell towards ambient, 0 = insulated
    charging_s: float  # terminus opportunity charge (bus-route), 0 = none
    soc: float  # start SOC
    route_scale: float  # 1: ~25 min route, 2: ~45 min (bus-route)

    @property
    def pack_class(self) -> str:
        return f"{self.pack.removeprefix('160S').lower()}-" + (
            "cool" if self.cooling_w_per_k > 0 else "ins"
        )

    def spec(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _drive(split: str, cycle: str, pack_class: str, driver: str, ambient_c: float,
           seed: int, soc: float, scale: float = 1.0, charging_s: float = 0.0) -> Drive:  # fmt: skip
    vehicle, pack, cooling = PACKS[pack_class]
    parts = ["bus" if cycle == "bus-route" else cycle, pack_class.split("-")[0],
             _DRIVER_TAG[driver], f"{ambient_c:g}c", pack_class.split("-")[1]]  # fmt: skip
    if cycle == "bus-route":
        parts.append(f"s{seed}")
        if scale != 1:
            parts.append(f"x{scale:g}")
        if charging_s:
            parts.append("chg")
    return Drive("-".join(parts), split, cycle, driver, seed, float(ambient_c), vehicle, pack,
                 cooling, float(charging_s), soc, float(scale))  # fmt: skip


def _bus(split: str, pack_class: str, driver: str, ambient_c: float, seed: int, soc: float,
         scale: float = 1.0, charge: bool = False) -> Drive:  # fmt: skip
    return _drive(split, "bus-route", pack_class, driver, ambient_c, seed, soc, scale,
                  CHARGE_S if charge else 0.0)  # fmt: skip


def _nedc(split: str, pack_class: str, driver: str, ambient_c: float, soc: float) -> Drive:
    return _drive(split, "nedc", pack_class, driver, ambient_c, 0, soc)


DRIVES: tuple[Drive, ...] = (
    # train: bus routes, seeds 1-10
    _bus("train", "5p-ins", "aggressive", 25, 1, 0.90, scale=2),
    _bus("train", "5p-ins", "gentle", 15, 2, 0.80, scale=2),
    _bus("train", "5p-ins", "A", 25, 3, 0.70, scale=2),
    _bus("train", "5p-ins", "C", 20, 4, 0.85, scale=2),
    _bus("train", "5p-ins", "aggressive", 45, 5, 0.65, charge=True),
    _bus("train", "5p-ins", "B", 30, 6, 0.75),
    _bus("train", "5p-ins", "D", 20, 7, 0.60, scale=2),
    _bus("train", "5p-ins", "aggressive", 15, 8, 0.95),
    _bus("train", "5p-cool", "aggressive", 15, 9, 0.90, scale=2),
    _bus("train", "5p-cool", "D", 25, 10, 0.65, charge=True),
    _bus("train", "5p-cool", "gentle", 40, 1, 0.70, scale=2),
    _bus("train", "5p-cool", "A", 45, 2, 0.85),
    _bus("train", "5p-cool", "C", 35, 3, 0.55),
    _bus("train", "5p-cool", "B", 20, 4, 0.80, scale=2, charge=True),
    _bus("train", "5p-cool", "aggressive", 30, 5, 0.75, scale=2),
    _bus("train", "5p-cool", "gentle", 25, 6, 0.60),
    _bus("train", "20p-ins", "aggressive", 35, 7, 0.90, scale=2),
    _bus("train", "20p-ins", "gentle", 25, 8, 0.70, charge=True),
    _bus("train", "20p-ins", "A", 15, 9, 0.60, charge=True),
    _bus("train", "20p-ins", "B", 45, 10, 0.80, scale=2),
    _bus("train", "20p-ins", "D", 40, 1, 0.50),
    _bus("train", "20p-ins", "C", 20, 2, 0.75, scale=2, charge=True),
    _bus("train", "20p-ins", "aggressive", 30, 3, 0.65, charge=True),
    _bus("train", "20p-ins", "gentle", 45, 4, 0.95, scale=2),
    # train: NEDC
    _nedc("train", "20p-ins", "gentle", 15, 0.90),
    _nedc("train", "20p-ins", "aggressive", 35, 0.70),
    _nedc("train", "5p-ins", "A", 25, 0.80),
    _nedc("train", "5p-cool", "gentle", 40, 0.85),
    _nedc("train", "5p-ins", "aggressive", 45, 0.60),
    # val: seeds 11-13
    _bus("val", "5p-ins", "aggressive", 35, 11, 0.85),
    _bus("val", "5p-ins", "gentle", 20, 12, 0.75),
    _bus("val", "5p-cool", "gentle", 15, 12, 0.70, charge=True),
    _bus("val", "5p-cool", "aggressive", 45, 13, 0.80, scale=2),
    _bus("val", "20p-ins", "gentle", 25, 11, 0.90, scale=2),
    _bus("val", "20p-ins", "aggressive", 40, 13, 0.60, charge=True),
    _nedc("val", "20p-ins", "gentle", 45, 0.80),
    _nedc("val", "5p-cool", "B", 15, 0.75),
    # test: seeds 21-26, never used in train or val
    _bus("test", "5p-ins", "gentle", 15, 21, 0.90),
    _bus("test", "5p-ins", "aggressive", 35, 22, 0.70, scale=2),
    _bus("test", "5p-cool", "gentle", 45, 23, 0.80, charge=True),
    _bus("test", "5p-cool", "aggressive", 25, 24, 0.60),
    _bus("test", "20p-ins", "gentle", 35, 25, 0.85, charge=True),
    _bus("test", "20p-ins", "aggressive", 15, 26, 0.75, scale=2),
    _nedc("test", "20p-ins", "A", 25, 0.90),
    _nedc("test", "5p-ins", "gentle", 35, 0.70),
)  # fmt: skip


def check_manifest(drives: Sequence[Drive] = DRIVES) -> None:
    """Raise ValueError unless the manifest keeps its own rules (see the module docstring)."""
    names = [d.name for d in drives]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate names: {sorted({n for n in names if names.count(n) > 1})}")
    for d in drives:
        if d.split not in SPLITS or d.cycle not in ("bus-route", "nedc"):
            raise ValueError(f"{d.name}: bad split or cycle")
        if not 0.5 <= d.soc <= 0.95 or d.route_scale not in (1.0, 2.0):
            raise ValueError(f"{d.name}: start SOC must be 0.5-0.95, route_scale 1 or 2")
        if d.cycle == "nedc" and (d.seed or d.charging_s or d.route_scale != 1):
            raise ValueError(f"{d.name}: the NEDC takes no seed, charging or route scale")
    bus = [d for d in drives if d.cycle == "bus-route"]
    seen = {d.seed for d in bus if d.split == "train"}
    for split in ("val", "test"):
        seeds = {d.seed for d in bus if d.split == split}
        if seeds & seen:
            raise ValueError(f"{split} reuses route seeds {sorted(seeds & seen)} of earlier splits")
        seen |= seeds
        for pc in PACKS:
            for drv in ("gentle", "aggressive"):
                if not any(d.split == split and d.pack_class == pc and d.driver == drv
                           for d in bus):  # fmt: skip
                    raise ValueError(f"{split} has no {drv} bus drive on the {pc} pack")
        for pack in ("160S5P", "160S20P"):
            if not any(d.split == split and d.cycle == "nedc" and d.pack == pack for d in drives):
                raise ValueError(f"{split} has no NEDC drive on the {pack} pack")


check_manifest()


def _select(splits: Iterable[str] | None = None, names: Iterable[str] | None = None) -> list[Drive]:
    by_name = {d.name: d for d in DRIVES}
    wanted = set(names or ())
    unknown = sorted(wanted - by_name.keys())
    if unknown:
        raise ValueError(f"unknown drive name(s): {', '.join(unknown)} (see --list)")
    splits = set(splits or ())
    return [
        d for d in DRIVES if (not splits or d.split in splits) and (not wanted or d.name in wanted)
    ]


def _run(argv: Sequence[object]) -> None:
    from packtherm.service.cli import main as packtherm

    args = [str(a) for a in argv]
    rc = packtherm(args)
    if rc != 0:
        raise RuntimeError(f"packtherm {' '.join(args)} failed with exit code {rc}")


def _build_one(drive: Drive, work: Path) -> str | None:
    """Simulate `drive` and replay it through the physics cell; None or an error message."""
    from packtherm.drivers.vehicle_file import load_vehicle

    out = work / f"{drive.name}.csv"
    part = work / f".{drive.name}.part.csv"
    vehicle = ROOT / drive.vehicle
    try:
        v = load_vehicle(vehicle)
        if f"{v.pack_series}S{v.pack_parallel}P" != drive.pack:
            raise RuntimeError(f"{drive.vehicle} is a {v.pack_series}S{v.pack_parallel}P pack")
        with tempfile.TemporaryDirectory(dir=work, prefix=f".sim-{drive.name}-") as sim:
            _run(["simulate", "--cycle", drive.cycle, "--driver", drive.driver,
                  "--ambient", drive.ambient_c, "--soc", drive.soc, "--seed", drive.seed,
                  "--vehicle", vehicle, "--cooling", drive.cooling_w_per_k,
                  "--charging", drive.charging_s, "--route-scale", drive.route_scale,
                  "--out", sim])  # fmt: skip
            _run(["reference", "drive", "--from", Path(sim) / "drive.csv", "--pack", drive.pack,
                  "--cooling", drive.cooling_w_per_k, "--out", part])  # fmt: skip
        os.replace(part, out)
    except Exception as exc:  # one drive's failure is reported, the others still build
        part.unlink(missing_ok=True)
        return f"{type(exc).__name__}: {exc}"
    return None


def _stats(csv: Path, drive: Drive) -> dict[str, Any]:
    import numpy as np

    from packtherm.drivers.csv_log import read_drive_log
    from packtherm.models.reference.parameters import CAPACITY_AH

    log = read_drive_log(csv)
    series, parallel = (int(x) for x in drive.pack.removesuffix("P").split("S"))
    c_rate = np.abs(log["current_a"]) / parallel / CAPACITY_AH
    cell_v = log["voltage_v"] / series
    temp = log["temp_c"]
    return {
        "csv": csv.name,
        "samples": len(log["time_s"]),
        "duration_s": float(log["time_s"][-1] - log["time_s"][0]),
        "temp_rise_k": round(float(temp.max() - temp[0]), 4),
        "temp_max_c": round(float(temp.max()), 4),
        "peak_c_rate": round(float(c_rate.max()), 3),
        "rms_c_rate": round(float(np.sqrt(np.mean(c_rate**2))), 3),
        "soc_end": round(float(log["soc_pct"][-1]) / 100.0, 4),
        "cell_v_min": round(float(cell_v.min()), 4),
        "cell_v_max": round(float(cell_v.max()), 4),
        "sha256": hashlib.sha256(csv.read_bytes()).hexdigest(),
    }


def load_manifest(work_dir: str | Path = DEFAULT_WORK) -> dict[str, Any]:
    """work_dir/manifest.json: {"drives": [...], "totals": {split: ...}, "missing": [...]}."""
    path = Path(work_dir) / MANIFEST
    if not path.is_file():
        return {"drives": [], "totals": {}, "missing": [d.name for d in DRIVES]}
    return json.loads(path.read_text())


def _write_manifest(work: Path) -> dict[str, Any]:
    from importlib.metadata import PackageNotFoundError, version

    from packtherm.models.reference.parameters import PARAMETER_VERSION

    def ver(pkg: str) -> str | None:
        try:
            return version(pkg)
        except PackageNotFoundError:
            return None

    old = {d["name"]: d for d in load_manifest(work)["drives"]}
    drives, missing = [], []
    for d in DRIVES:
        csv = work / f"{d.name}.csv"
        if not csv.is_file():
            missing.append(d.name)
            continue
        prev = old.get(d.name)
        digest = hashlib.sha256(csv.read_bytes()).hexdigest()
        if prev and prev.get("sha256") == digest and {k: prev[k] for k in d.spec()} == d.spec():
            drives.append(prev)  # unchanged: no need to re-read the log
        else:
            drives.append({**d.spec(), **_stats(csv, d)})
    totals = {}
    for split in SPLITS:
        rows = [r for r in drives if r["split"] == split]
        seconds = sum(r["duration_s"] for r in rows)
        totals[split] = {"drives": len(rows), "hours": round(seconds / 3600, 3)}
    hours = sum(t["hours"] for t in totals.values()) or 1.0
    for t in totals.values():
        t["share"] = round(t["hours"] / hours, 3)
    manifest = {
        "about": "reference drives (PyBaMM DFN physics cell), built by tools/reference_drives.py",
        "versions": {
            "packtherm": ver("packtherm"),
            "pybamm": ver("pybamm"),
            "reference_parameters": PARAMETER_VERSION,
        },
        "totals": totals,
        "missing": missing,
        "drives": drives,
    }
    tmp = work / f".{MANIFEST}.part"
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    os.replace(tmp, work / MANIFEST)
    return manifest


def _up_to_date(drive: Drive, work: Path, old: dict[str, dict[str, Any]]) -> bool:
    """The csv exists and was built from this recipe (or no manifest says otherwise)."""
    if not (work / f"{drive.name}.csv").is_file():
        return False
    prev = old.get(drive.name)
    return prev is None or {k: prev.get(k) for k in drive.spec()} == drive.spec()


def build(work_dir: str | Path = DEFAULT_WORK, names: Iterable[str] | None = None,
          jobs: int = 1, splits: Iterable[str] | None = None) -> list[Path]:  # fmt: skip
    """Build the named drives (default: all) that are missing; return their csv paths.

    Writes work_dir/manifest.json for every drive present. Raises RuntimeError naming the
    drives that failed, after building the others.
    """
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    selected = _select(splits, names)
    old = {d["name"]: d for d in load_manifest(work)["drives"]}
    todo = [d for d in selected if not _up_to_date(d, work, old)]
    for d in todo:
        if (work / f"{d.name}.csv").is_file():
            print(f"[{d.name}] recipe changed since it was built: rebuilding", flush=True)
            (work / f"{d.name}.csv").unlink()
    print(f"{len(selected) - len(todo)} of {len(selected)} drives present, building {len(todo)}"
          f" with {jobs} job(s) in {work}", flush=True)  # fmt: skip
    failed: dict[str, str] = {}
    t0 = time.perf_counter()
    if jobs > 1 and len(todo) > 1:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")  # one core per drive
        import multiprocessing

        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_build_one, d, work): d for d in todo}
            for fut in as_completed(futures):
                d = futures[fut]
                try:
                    err = fut.result()
                except Exception as exc:  # the worker process died
                    err = f"{type(exc).__name__}: {exc}"
                _report(d, err, failed, t0)
    else:
        for d in todo:
            _report(d, _build_one(d, work), failed, t0)
    _write_manifest(work)
    if failed:
        raise RuntimeError(
            "failed: " + "; ".join(f"{name} ({err})" for name, err in failed.items())
        )
    return [work / f"{d.name}.csv" for d in selected]


def _report(drive: Drive, err: str | None, failed: dict[str, str], t0: float) -> None:
    clock = f"{time.perf_counter() - t0:6.0f} s"
    if err is None:
        print(f"[{drive.name}] done at {clock}", flush=True)
    else:
        failed[drive.name] = err
        print(f"[{drive.name}] FAILED at {clock}: {err}", file=sys.stderr, flush=True)


def _table(drives: Sequence[Drive], built: dict[str, dict[str, Any]]) -> str:
    head = (f"{'name':34s} {'split':5s} {'cycle':9s} {'driver':10s} {'seed':>4s} {'amb':>4s} "
            f"{'pack':7s} {'hA':>3s} {'chg':>4s} {'soc':>4s} {'x':>2s} "
            f"{'dur[min]':>8s} {'rise[K]':>7s} {'peakC':>5s}")  # fmt: skip
    lines = [head]
    for d in drives:
        b = built.get(d.name)
        extra = (
            f"{b['duration_s'] / 60:8.1f} {b['temp_rise_k']:7.2f} {b['peak_c_rate']:5.2f}"
            if b
            else f"{'-':>8s} {'-':>7s} {'-':>5s}"
        )
        lines.append(
            f"{d.name:34s} {d.split:5s} {d.cycle:9s} {d.driver:10s} {d.seed:4d} "
            f"{d.ambient_c:4g} {d.pack:7s} {d.cooling_w_per_k:3g} {d.charging_s:4g} "
            f"{d.soc:4.2f} {d.route_scale:2g} {extra}"
        )
    return "\n".join(lines)


def _totals(manifest: dict[str, Any]) -> str:
    return "\n".join(
        f"{split:5s}: {t['drives']:3d} drives, {t['hours']:6.2f} h ({100 * t['share']:.1f} %)"
        for split, t in manifest["totals"].items()
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=DEFAULT_WORK, help=f"default {DEFAULT_WORK}")
    ap.add_argument("--split", nargs="+", choices=SPLITS, help="only these splits")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these drives")
    ap.add_argument("--list", action="store_true", help="print the manifest, run nothing")
    ap.add_argument("--jobs", type=int, default=1, help="drives built in parallel (default 1)")
    args = ap.parse_args(argv)
    try:
        selected = _select(args.split, args.only)
    except ValueError as exc:
        ap.error(str(exc))
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    if args.list:
        built = {d["name"]: d for d in load_manifest(args.work)["drives"]}
        print(_table(selected, built))
        return 0
    t0 = time.perf_counter()
    rc = 0
    try:
        build(args.work, args.only, jobs=args.jobs, splits=args.split)
    except RuntimeError as exc:
        print(f"reference_drives: {exc}", file=sys.stderr)
        rc = 1
    manifest = load_manifest(args.work)
    built = {d["name"]: d for d in manifest["drives"]}
    print(_table(selected, built))
    print(_totals(manifest))
    print(f"wall time {time.perf_counter() - t0:.0f} s; manifest {args.work / MANIFEST}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
