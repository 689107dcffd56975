"""`packtherm reference hppc|ocv|drive|sanity`: data from the independent physics cell.

The physics cell is PyBaMM's DFN (models/reference_cell.py; needs the `reference` extra).
Generated files are cached under $PACKTHERM_CACHE_DIR (default
~/.cache/packtherm/reference), keyed by a hash of everything that determines them (the
command, its inputs, the input file's bytes, the parameter-set version and PyBaMM's
version), so a second identical request copies the cached file instead of re-solving.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.drivers.csv_log import (
    LogFormatError,
    read_drive_log,
    write_drive_log,
    write_hppc_log,
)
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.protocols.hppc import HppcProtocol
from packtherm.models.protocols.ocv_test import OcvTestProtocol
from packtherm.models.reference import dfn as rc

from ..errors import UserError

AMBIENT_RANGE_C = (-20.0, 60.0)
SANITY_C_RATES = (0.05, 0.5, 1.0, 2.0, 3.0)
SANITY_TEMPS_C = (15.0, 25.0, 35.0, 45.0)
SANITY_PULSE_C_RATES = (0.5, 1.0, 2.0, 3.0)
SANITY_PULSE_SOC = (0.1, 0.2, 0.5, 0.8, 0.9)
SANITY_SOC = (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reference",
        help="generate reference data from the PyBaMM physics cell (needs the 'reference' extra)",
    )
    rsub = p.add_subparsers(dest="reference_command", metavar="WHAT", required=True)

    h = rsub.add_parser("hppc", help="HPPC test of one cell at one ambient temperature")
    h.add_argument(
        "--ambient",
        type=float,
        required=True,
        metavar="DEG_C",
        help="ambient and start temperature",
    )
    h.add_argument("--out", required=True, metavar="FILE.csv", help="HPPC CSV to write")
    _common(h)
    h.set_defaults(func=run_hppc)

    o = rsub.add_parser(
        "ocv", help="low-rate pseudo-OCV test (discharge, rest, charge) at one ambient"
    )
    o.add_argument(
        "--ambient",
        type=float,
        required=True,
        metavar="DEG_C",
        help="ambient and start temperature",
    )
    o.add_argument("--out", required=True, metavar="FILE.csv", help="HPPC-format CSV to write")
    o.add_argument(
        "--rate", type=float, default=0.05, metavar="C", help="C-rate of both sweeps (default C/20)"
    )
    o.add_argument(
        "--sample", type=float, default=60.0, metavar="S", help="sample period in s (default 60)"
    )
    _common(o)
    o.set_defaults(func=run_ocv)

    d = rsub.add_parser("drive", help="run a drive log's pack current through the physics cell")
    d.add_argument(
        "--from", dest="source", required=True, metavar="DRIVE.csv", help="drive log to replay"
    )
    d.add_argument("--pack", required=True, metavar="160S20P", help="series x parallel cells")
    d.add_argument("--out", required=True, metavar="FILE.csv", help="drive log to write")
    _common(d)
    d.set_defaults(func=run_drive)

    s = rsub.add_parser("sanity", help="print capacity, resistance and dOCV/dT checks")
    s.add_argument("--model", choices=rc.MODEL_KINDS, default=rc.DEFAULT_MODEL)
    s.set_defaults(func=run_sanity)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--cooling",
        type=float,
        default=0.0,
        metavar="W_PER_K",
        help="cell hA towards ambient in W/K (default 0 = insulated)",
    )
    p.add_argument(
        "--model",
        choices=rc.MODEL_KINDS,
        default=rc.DEFAULT_MODEL,
        help=f"PyBaMM model (default {rc.DEFAULT_MODEL}; SPMe is ~4x faster, ~1 mV off)",
    )
    p.add_argument("--no-cache", action="store_true", help="solve even if a cached file exists")


def _require_pybamm() -> str:
    try:
        import pybamm
    except ImportError:
        raise UserError(
            "the reference commands need PyBaMM: pip install 'packtherm[reference]'"
        ) from None
    pybamm.set_logging_level("ERROR")
    return str(pybamm.__version__)


def _check_cooling(value: float) -> None:
    if not math.isfinite(value) or value < 0:
        raise UserError(f"--cooling must be a finite hA >= 0 W/K, got {value!r}")


def cache_dir() -> Path:
    env = os.environ.get("PACKTHERM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "packtherm" / "reference"


def cache_key(fields: dict[str, Any]) -> str:
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _from_cache(key: str, out: Path, enabled: bool) -> bool:
    cached = cache_dir() / f"{key}.csv"
    if enabled and cached.is_file():
        try:
            shutil.copyfile(cached, out)
        except OSError as exc:
            raise UserError(f"{out}: cannot write ({exc.strerror})") from None
        print(f"{out}: copied from cache {cached}")
        return True
    return False


def _to_cache(key: str, out: Path) -> None:
    d = cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f"{key}.csv.tmp"
        shutil.copyfile(out, tmp)
        tmp.replace(d / f"{key}.csv")
    except OSError as exc:  # a cache that cannot be written is not an error
        print(f"note: cache not written ({exc.strerror}: {d})")


def _out_path(text: str) -> Path:
    out = Path(text)
    if not out.parent.is_dir():
        raise UserError(f"--out: directory {str(out.parent)!r} does not exist")
    return out


def _excursions(voltage_v: np.ndarray) -> int:
    return int(np.count_nonzero((voltage_v < rc.VOLTAGE_MIN_V) | (voltage_v > rc.VOLTAGE_MAX_V)))


def _check_ambient(value: float) -> None:
    lo, hi = AMBIENT_RANGE_C
    if not (math.isfinite(value) and lo <= value <= hi):
        raise UserError(f"--ambient must be within {lo:g}..{hi:g} degC, got {value!r}")


def _hppc_table(run: rc.ReferenceRun) -> dict[str, np.ndarray]:
    return {
        "time_s": run.time_s,
        "current_a": run.current_a,
        "voltage_v": run.voltage_v,
        "temp_c": run.temp_c,
        "ambient_c": run.ambient_c,
        "soc_pct": 100.0 * run.soc,
    }


def run_ocv(args: argparse.Namespace) -> int:
    _require_pybamm()
    _check_cooling(args.cooling)
    _check_ambient(args.ambient)
    if not (math.isfinite(args.sample) and 1.0 <= args.sample <= 600.0):
        raise UserError(f"--sample must be within 1..600 s, got {args.sample!r}")
    try:
        protocol = OcvTestProtocol(c_rate=args.rate)
    except ValueError as exc:
        raise UserError(f"--rate: {exc}") from None
    out = _out_path(args.out)
    solved = _solve_cached(
        args,
        out,
        {"what": "ocv", "protocol": repr(protocol), "sample_s": args.sample,
         "ambient_c": args.ambient, "cooling_w_per_k": args.cooling},
        lambda: rc.run_ocv_test(args.ambient, args.cooling, args.model, protocol, args.sample),
        f"OCV test at {args.ambient:g} degC",
        lambda run: (write_hppc_log, _hppc_table(run)),
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} C/{1 / args.rate:g} OCV test at {args.ambient:g} degC, hA "
        f"{args.cooling:g} W/K, {run.time_s[-1] / 3600:.1f} h in {seconds:.1f} s; "
        f"{run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V, "
        f"{run.temp_c.min():.2f}-{run.temp_c.max():.2f} degC, SOC down to {run.soc.min():.3f}"
    )
    return 0


def run_hppc(args: argparse.Namespace) -> int:
    _require_pybamm()
    _check_cooling(args.cooling)
    _check_ambient(args.ambient)
    out = _out_path(args.out)
    solved = _solve_cached(
        args,
        out,
        {"what": "hppc", "protocol": repr(HppcProtocol()), "ambient_c": args.ambient,
         "cooling_w_per_k": args.cooling},
        lambda: rc.run_hppc(args.ambient, args.cooling, args.model),
        f"HPPC at {args.ambient:g} degC",
        lambda run: (write_hppc_log, _hppc_table(run)),
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} HPPC at {args.ambient:g} degC, hA {args.cooling:g} W/K, "
        f"{run.time_s[-1] / 3600:.2f} h in {seconds:.1f} s; "
        f"{run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V "
        f"({_excursions(run.voltage_v)} samples outside {rc.VOLTAGE_MIN_V}-{rc.VOLTAGE_MAX_V} V), "
        f"{run.temp_c.min():.2f}-{run.temp_c.max():.2f} degC, final SOC {run.soc[-1]:.3f}"
    )
    return 0


def run_drive(args: argparse.Namespace) -> int:
    _require_pybamm()
    _check_cooling(args.cooling)
    try:
        pack = PackLayout.parse(args.pack)
    except ValueError as exc:
        raise UserError(f"--pack: {exc}") from None
    source = Path(args.source)
    try:
        log = read_drive_log(source)
    except LogFormatError as exc:
        raise UserError(str(exc)) from None
    if len(log["time_s"]) < 2:
        raise UserError(f"{source}: a drive log needs at least 2 rows")
    soc0 = float(log["soc_pct"][0]) / 100.0
    if not 0.0 <= soc0 <= 1.0:
        raise UserError(f"{source}: row 2, column soc_pct: {100 * soc0!r} is not in 0..100")
    lo, hi = AMBIENT_RANGE_C
    for col in ("temp_c", "ambient_c"):
        bad = np.nonzero((log[col] < lo) | (log[col] > hi))[0]
        if bad.size:
            raise UserError(
                f"{source}: row {bad[0] + 2}, column {col}: {log[col][bad[0]]!r} is outside "
                f"{lo:g}..{hi:g} degC"
            )
    out = _out_path(args.out)

    def drive_table(run: rc.ReferenceRun) -> tuple[Any, dict[str, np.ndarray]]:
        table = dict(log)
        table["voltage_v"] = pack.series * run.voltage_v
        table["soc_pct"] = 100.0 * run.soc
        table["temp_c"] = run.temp_c
        return write_drive_log, table

    solved = _solve_cached(
        args,
        out,
        {"what": "drive", "source_sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
         "pack": [pack.series, pack.parallel], "cooling_w_per_k": args.cooling},
        lambda: rc.run_profile(
            log["time_s"], log["current_a"] / pack.parallel, log["ambient_c"], args.cooling,
            initial_soc=soc0, initial_temp_c=float(log["temp_c"][0]), kind=args.model,
        ),
        str(source),
        drive_table,
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} cell in {pack.series}S{pack.parallel}P, hA {args.cooling:g} W/K, "
        f"{run.time_s[-1] - run.time_s[0]:.0f} s of drive in {seconds:.1f} s; "
        f"cell {run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V "
        f"({_excursions(run.voltage_v)} samples outside {rc.VOLTAGE_MIN_V}-{rc.VOLTAGE_MAX_V} V), "
        f"temperature {run.temp_c[0]:.2f} -> {run.temp_c[-1]:.2f} degC "
        f"(max {run.temp_c.max():.2f}), SOC {soc0:.3f} -> {run.soc[-1]:.3f}"
    )
    return 0


def _solve_cached(
    args: argparse.Namespace,
    out: Path,
    fields: dict[str, Any],
    solve: Callable[[], rc.ReferenceRun],
    what: str,
    output: Callable[[rc.ReferenceRun], tuple[Any, dict[str, np.ndarray]]],
) -> tuple[rc.ReferenceRun, float] | None:
    """Copy `out` from the cache, or solve, write and cache it; None when cached.

    The cache key is `fields` plus the model, the parameter version and PyBaMM's version.
    A solver failure is a one-line error naming `what`. Returns (run, solve seconds).
    """
    key = cache_key(
        {**fields, "model": args.model, "version": rc.PARAMETER_VERSION,
         "pybamm": _require_pybamm()}
    )  # fmt: skip
    if _from_cache(key, out, not args.no_cache):
        return None
    t0 = time.perf_counter()
    try:
        run = solve()
    except RuntimeError as exc:
        raise UserError(f"{what}: {exc}") from None
    seconds = time.perf_counter() - t0
    writer, table = output(run)
    _write_or_fail(writer, out, table)
    _to_cache(key, out)
    return run, seconds


def _write_or_fail(writer: Any, out: Path, table: dict[str, np.ndarray]) -> None:
    try:
        writer(out, table)
    except OSError as exc:
        raise UserError(f"{out}: cannot write ({exc.strerror})") from None


def sanity_numbers(kind: str = rc.DEFAULT_MODEL) -> dict[str, Any]:
    """The sanity-report numbers (also used by the tests' plausibility bands)."""
    capacity = {r: rc.capacity_test_ah(r, kind=kind) for r in SANITY_C_RATES}
    resistance = {
        (temp, rate): rc.pulse_resistance_ohm(rate * rc.CAPACITY_AH, temp, kind=kind)
        for temp in SANITY_TEMPS_C
        for rate in SANITY_PULSE_C_RATES
    }
    resistance_soc = {
        (temp, soc): rc.pulse_resistance_ohm(rc.CAPACITY_AH, temp, soc=soc, kind=kind)[1]
        for temp in SANITY_TEMPS_C
        for soc in SANITY_PULSE_SOC
    }
    soc = np.asarray(SANITY_SOC)
    return {
        "capacity": capacity,
        "resistance": resistance,
        "resistance_soc": resistance_soc,
        "entropic": dict(zip(SANITY_SOC, rc.entropic_coefficient_v_per_k(soc), strict=True)),
    }


def run_sanity(args: argparse.Namespace) -> int:
    _require_pybamm()
    t0 = time.perf_counter()
    n = sanity_numbers(args.model)
    print(
        f"reference cell: PyBaMM {args.model}, Prada2013 LFP scaled to {rc.CAPACITY_AH:g} Ah "
        f"(electrode area {rc.electrode_area_m2():.3f} m2), m c = {rc.thermal_mass_j_per_k():.1f} J/K"
    )
    print("\ncapacity at 25 degC, CC discharge from SOC 1 (OCV 3.65 V) to 2.5 V, hA 10 W/K:")
    print("  C-rate  current_a  capacity_ah  of_nominal_pct  energy_wh")
    for rate, (cap, wh) in n["capacity"].items():
        print(
            f"  {rate:6.2f}  {rate * rc.CAPACITY_AH:9.1f}  {cap:11.3f}  "
            f"{100 * cap / rc.CAPACITY_AH:14.1f}  {wh:9.2f}"
        )
    print("\n10 s discharge-pulse resistance (OCV - V(10 s)) / I at SOC 0.5, isothermal, mOhm")
    print("(in brackets: the resistance 1 ms into the pulse):")
    print(
        "  temp_c "
        + "".join(f"{f'{r:g}C ({r * rc.CAPACITY_AH:g} A)':>22}" for r in SANITY_PULSE_C_RATES)
    )
    for temp in SANITY_TEMPS_C:
        cells = "".join(
            f"{f'{r10 * 1e3:.3f} ({r1 * 1e3:.3f})':>22}"
            for (r1, r10) in (n["resistance"][(temp, r)] for r in SANITY_PULSE_C_RATES)
        )
        print(f"  {temp:6.0f} {cells}")
    print("\n10 s 1C (20 A) discharge-pulse resistance vs SOC, isothermal, mOhm:")
    print("  temp_c " + "".join(f"{f'SOC {s:g}':>10}" for s in SANITY_PULSE_SOC))
    for temp in SANITY_TEMPS_C:
        cells = "".join(f"{n['resistance_soc'][(temp, s)] * 1e3:10.3f}" for s in SANITY_PULSE_SOC)
        print(f"  {temp:6.0f} {cells}")
    print("\nentropic coefficient dOCV/dT at rest, mV/K:")
    print(
        "  "
        + "  ".join(f"SOC {s:4.2f}: {v * 1e3:+.3f}" for s, v in list(n["entropic"].items())[:7])
    )
    print(
        "  "
        + "  ".join(f"SOC {s:4.2f}: {v * 1e3:+.3f}" for s, v in list(n["entropic"].items())[7:])
    )
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    return 0
