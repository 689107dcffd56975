"""The estimator's test set: physics of other parameterisations, a cell identified from each.

    python tools/estimator_testset.py [--work DIR] [--physics NAME ...] [--only DRIVE ...]
                                      [--list] [--commit DIR]

What it is. For every parameterisation of `PHYSICS_SET` (models/reference/physics.py, each
with its reason) the physics cell's HPPC at 15/25/35/45 degC in the accuracy bench's
chamber (hA 3 W/K, packtherm's own protocol: `packtherm reference hppc --physics NAME`),
then `packtherm identify` on those four files: the cell file a lab would have made of that
cell (mass, heat capacity and voltage limits from the bundled cell's data sheet, as
`identify --base` keeps them). Then the drives of `DRIVES` on that physics (`packtherm
simulate` for the pack current, `packtherm reference drive --physics NAME`): bus routes
and the NEDC, gentle and aggressive drivers, 15-45 degC, the 160S5P pack insulated and
cooled (hA 0.42, 1 and 2 W/K per cell), the 160S20P pack.

Splits. `tune` drives may be used to choose the estimator's settings; `test` drives never
are (the bench's default and the figures in docs/estimator.md). The route seeds of the
two never meet (tune 51-57, test 61-69), and `lean-electrolyte` is test only: a physics
no setting was chosen on. DIR/manifest.json lists every drive (recipe, split, physics,
duration, temperature rise, sha256) and every cell file with the HPPC it came from.

`--commit DIR` writes the gzipped drives, HPPC files, cells and the manifest to DIR
(default tests/data/reference/physics), which the bench and the tests read. PyBaMM runs
once per file with one process (about 3 min an HPPC, 20-40 s a drive) and is cached
(`~/.cache/packtherm/reference`); an existing file is not rebuilt.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_WORK = ROOT / "out" / "estimator-testset"
DEFAULT_COMMIT = ROOT / "tests" / "data" / "reference" / "physics"
MANIFEST = "manifest.json"
AMBIENTS_C = (15, 25, 35, 45)
HPPC_CHAMBER_W_PER_K = 3.0  # the accuracy bench's chamber for packtherm's protocol
CHARGE_S = 300.0
# physics -> the splits it holds (lean-electrolyte: test only)
PHYSICS_SET = {
    "slow-kinetics": ("tune", "test"),
    "fast-kinetics": ("tune", "test"),
    "lean-electrolyte": ("test",),
}
VEHICLES = {
    "160S5P": "deploy/vehicles/city-bus-160s5p.yaml",
    "160S20P": "deploy/vehicles/city-bus.yaml",
}


@dataclass(frozen=True)
class Recipe:
    """A drive's `packtherm simulate` arguments and its cooling (physics aside)."""

    split: str
    cycle: str  # bus-route | nedc
    driver: str
    ambient_c: float
    pack: str  # 160S5P | 160S20P
    cooling_w_per_k: float
    soc: float
    seed: int = 0  # the bus route; 0 on the NEDC
    route_scale: float = 1.0
    charging_s: float = 0.0

    @property
    def name(self) -> str:
        cool = f"cool{self.cooling_w_per_k:g}" if self.cooling_w_per_k > 0 else "ins"
        parts = ["bus" if self.cycle == "bus-route" else "nedc",
                 self.pack.removeprefix("160S").lower(), {"aggressive": "aggr"}.get(self.driver, self.driver),
                 f"{self.ambient_c:g}c", cool]  # fmt: skip
        if self.cycle == "bus-route":
            parts.append(f"s{self.seed}")
            if self.route_scale != 1:
                parts.append(f"x{self.route_scale:g}")
            if self.charging_s:
                parts.append("chg")
        return "-".join(parts)


def _bus(split, pack, driver, amb, cooling, seed, soc, scale=1.0, charge=False) -> Recipe:
    return Recipe(split, "bus-route", driver, float(amb), pack, float(cooling), soc, seed,
                  float(scale), CHARGE_S if charge else 0.0)  # fmt: skip


def _nedc(split, pack, driver, amb, cooling, soc) -> Recipe:
    return Recipe(split, "nedc", driver, float(amb), pack, float(cooling), soc)


RECIPES: tuple[Recipe, ...] = (
    # tune: seeds 51-58
    _bus("tune", "160S5P", "aggressive", 20, 0.42, 51, 0.90),
    _bus("tune", "160S5P", "aggressive", 35, 0.0, 52, 0.80),
    _bus("tune", "160S5P", "gentle", 15, 1.0, 53, 0.85),
    _bus("tune", "160S5P", "aggressive", 40, 2.0, 54, 0.75, charge=True),
    _bus("tune", "160S5P", "aggressive", 25, 0.0, 57, 0.90, scale=2),
    _bus("tune", "160S20P", "aggressive", 25, 0.0, 55, 0.90),
    _bus("tune", "160S20P", "gentle", 45, 0.0, 56, 0.70),
    _nedc("tune", "160S5P", "gentle", 15, 0.42, 0.85),
    _nedc("tune", "160S20P", "aggressive", 40, 0.0, 0.75),
    # test: seeds 61-68, never tuned on
    _bus("test", "160S5P", "aggressive", 15, 0.42, 61, 0.90),
    _bus("test", "160S5P", "aggressive", 25, 0.0, 62, 0.85),
    _bus("test", "160S5P", "gentle", 35, 0.42, 63, 0.80, charge=True),
    _bus("test", "160S5P", "aggressive", 45, 2.0, 64, 0.70, scale=2),
    _bus("test", "160S5P", "gentle", 20, 0.0, 65, 0.75, scale=2),
    _bus("test", "160S5P", "aggressive", 30, 1.0, 68, 0.65),
    _bus("test", "160S5P", "aggressive", 15, 0.0, 69, 0.95, scale=2),
    _bus("test", "160S20P", "aggressive", 15, 0.0, 66, 0.85),
    _bus("test", "160S20P", "gentle", 40, 0.0, 67, 0.60, charge=True),
    _nedc("test", "160S20P", "gentle", 25, 0.0, 0.90),
    _nedc("test", "160S5P", "aggressive", 35, 1.0, 0.70),
)  # fmt: skip


def drives(physics: Sequence[str] | None = None) -> list[tuple[str, Recipe]]:
    """(physics, recipe) of every drive of the set, in order."""
    chosen = physics or tuple(PHYSICS_SET)
    return [(p, r) for p in chosen for r in RECIPES if r.split in PHYSICS_SET[p]]


def _check() -> None:
    names = [r.name for r in RECIPES]
    if len(set(names)) != len(names):
        raise ValueError("duplicate drive names")
    tune = {r.seed for r in RECIPES if r.split == "tune" and r.cycle == "bus-route"}
    test = {r.seed for r in RECIPES if r.split == "test" and r.cycle == "bus-route"}
    if tune & test:
        raise ValueError(f"test reuses tuning route seeds {sorted(tune & test)}")


_check()


def _packtherm(*argv: object) -> None:
    from packtherm.service.cli import main as packtherm

    args = [str(a) for a in argv]
    if packtherm(args) != 0:
        raise RuntimeError(f"packtherm {' '.join(args)} failed")


def build_cell(work: Path, physics: str) -> Path:
    """HPPC at the four ambients on `physics`, then `packtherm identify`: the cell file."""
    d = work / physics
    d.mkdir(parents=True, exist_ok=True)
    hppc = []
    for a in AMBIENTS_C:
        f = d / f"hppc_{a}c.csv"
        if not f.exists():
            part = d / f".hppc_{a}c.part.csv"
            _packtherm("reference", "hppc", "--physics", physics, "--ambient", a, "--cooling",
                       HPPC_CHAMBER_W_PER_K, "--out", part)  # fmt: skip
            part.replace(f)
        hppc.append(f)
    cell = d / "cell.yaml"
    if not cell.exists():  # run where the files are: the cell's provenance names no machine
        here = Path.cwd()
        os.chdir(d)
        try:
            _packtherm("identify", *(f.name for f in hppc), "--out", cell.name)
        finally:
            os.chdir(here)
    return cell


def build_drive(work: Path, physics: str, r: Recipe) -> Path:
    out = work / physics / f"{r.name}.csv"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(f".{r.name}.part.csv")
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".sim-") as sim:
        _packtherm("simulate", "--cycle", r.cycle, "--driver", r.driver, "--ambient", r.ambient_c,
                   "--soc", r.soc, "--seed", r.seed, "--vehicle", ROOT / VEHICLES[r.pack],
                   "--cooling", r.cooling_w_per_k, "--charging", r.charging_s,
                   "--route-scale", r.route_scale, "--out", sim)  # fmt: skip
        _packtherm("reference", "drive", "--physics", physics, "--from", Path(sim) / "drive.csv",
                   "--pack", r.pack, "--cooling", r.cooling_w_per_k, "--out", part)  # fmt: skip
    part.replace(out)
    return out


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _drive_stats(csv: Path, r: Recipe) -> dict[str, Any]:
    import numpy as np

    from packtherm.drivers.csv_log import read_drive_log

    log = read_drive_log(csv)
    parallel = int(r.pack.split("S")[1].removesuffix("P"))
    temp = log["temp_c"]
    return {
        "duration_s": float(log["time_s"][-1] - log["time_s"][0]),
        "temp_rise_k": round(float(temp.max() - temp[0]), 4),
        "peak_c_rate": round(float(np.abs(log["current_a"]).max()) / parallel / 20.0, 3),
    }


def write_manifest(work: Path, physics: Sequence[str]) -> dict[str, Any]:
    from importlib.metadata import version

    from packtherm.models.reference.physics import PHYSICS

    cells = {}
    for p in physics:
        d = work / p
        cells[p] = {
            "cell": f"{p}/cell.yaml",
            "hppc": [f"{p}/hppc_{a}c.csv" for a in AMBIENTS_C],
            "hppc_chamber_w_per_k": HPPC_CHAMBER_W_PER_K,
            "splits": list(PHYSICS_SET[p]),
            "factors": PHYSICS[p].factors(),
            "reason": PHYSICS[p].reason,
            "cell_sha256": _sha(d / "cell.yaml") if (d / "cell.yaml").exists() else None,
        }
    rows = []
    for p, r in drives(physics):
        csv = work / p / f"{r.name}.csv"
        if csv.exists():
            rows.append({"name": f"{p}/{r.name}", "physics": p, "csv": f"{p}/{r.name}.csv",
                         **dataclasses.asdict(r), **_drive_stats(csv, r),
                         "sha256": _sha(csv)})  # fmt: skip
    manifest = {
        "about": "estimator test set: physics of other parameterisations, a cell identified "
        "from each one's HPPC (tools/estimator_testset.py); tune drives may choose settings, "
        "test drives never",
        "versions": {"packtherm": version("packtherm"), "pybamm": version("pybamm")},
        "physics": cells,
        "drives": rows,
    }
    (work / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def commit(work: Path, dest: Path, manifest: dict[str, Any]) -> None:
    """Gzipped copies (no timestamps in the gzip header) of what the bench and tests read."""
    for p, c in manifest["physics"].items():
        (dest / p).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(work / c["cell"], dest / c["cell"])
        for f in c["hppc"]:
            _gzip(work / f, dest / f"{f}.gz")
    for row in manifest["drives"]:
        _gzip(work / row["csv"], dest / f"{row['csv']}.gz")
    out = json.loads(json.dumps(manifest))
    for c in out["physics"].values():
        c["hppc"] = [f"{f}.gz" for f in c["hppc"]]
    for row in out["drives"]:
        row["csv"] += ".gz"
    (dest / MANIFEST).write_text(json.dumps(out, indent=1) + "\n")


def _gzip(src: Path, dst: Path) -> None:
    with src.open("rb") as fin, gzip.GzipFile(dst, "wb", compresslevel=9, mtime=0) as fout:
        shutil.copyfileobj(fin, fout)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=DEFAULT_WORK)
    ap.add_argument("--physics", nargs="+", choices=tuple(PHYSICS_SET))
    ap.add_argument("--only", nargs="+", metavar="DRIVE", help="only these drive names")
    ap.add_argument("--list", action="store_true", help="print the drives, build nothing")
    ap.add_argument("--cells-only", action="store_true", help="HPPC and identify, no drives")
    ap.add_argument("--commit", type=Path, nargs="?", const=DEFAULT_COMMIT, metavar="DIR")
    args = ap.parse_args(argv)
    physics = args.physics or tuple(PHYSICS_SET)
    todo = [(p, r) for p, r in drives(physics) if not args.only or r.name in args.only]
    if args.list:
        for p, r in todo:
            print(f"{p:17s} {r.split:5s} {r.name}")
        return 0
    t0 = time.perf_counter()
    for p in physics:
        build_cell(args.work, p)
        print(f"[{p}] cell at {time.perf_counter() - t0:.0f} s", flush=True)
    if not args.cells_only:
        for p, r in todo:
            build_drive(args.work, p, r)
            print(f"[{p}/{r.name}] done at {time.perf_counter() - t0:.0f} s", flush=True)
    manifest = write_manifest(args.work, physics)
    if args.commit:
        commit(args.work, args.commit, manifest)
        print(f"committed to {args.commit}")
    print(f"{len(manifest['drives'])} drives; wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
