"""What the reference subcommands share: options, argument checks, and solve-or-copy."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.models.reference import dfn
from packtherm.models.reference import parameters as ref
from packtherm.models.reference.physics import BASE, PHYSICS
from packtherm.service.errors import UserError
from packtherm.service.extras import require
from packtherm.service.offline.reference_cache import cache_key, copy_from_cache, store_in_cache

AMBIENT_RANGE_C = (-20.0, 60.0)
Writer = Callable[[Path, dict[str, np.ndarray]], None]


def add_common_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--cooling",
        type=float,
        default=0.0,
        metavar="W_PER_K",
        help="cell hA towards ambient in W/K (default 0 = insulated)",
    )
    p.add_argument(
        "--model",
        choices=dfn.MODEL_KINDS,
        default=dfn.DEFAULT_MODEL,
        help=f"PyBaMM model (default {dfn.DEFAULT_MODEL}; SPMe is ~4x faster, ~1 mV off)",
    )
    add_physics_option(p)
    p.add_argument("--no-cache", action="store_true", help="solve even if a cached file exists")


def add_physics_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--physics",
        choices=tuple(PHYSICS),
        default=BASE,
        help=f"parameterisation of the physics cell (default {BASE}; the others: "
        "models/reference/physics.py, each with its reason)",
    )


def add_ambient_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ambient",
        type=float,
        required=True,
        metavar="DEG_C",
        help="ambient and start temperature",
    )


def require_pybamm() -> str:
    """PyBaMM's version (one line if it is missing or unsupported), its logging quietened."""
    found = require("pybamm")
    import pybamm

    pybamm.set_logging_level("ERROR")
    return found


def check_cooling(value: float) -> None:
    if not math.isfinite(value) or value < 0:
        raise UserError(f"--cooling must be a finite hA >= 0 W/K, got {value!r}")


def check_ambient(value: float) -> None:
    lo, hi = AMBIENT_RANGE_C
    if not (math.isfinite(value) and lo <= value <= hi):
        raise UserError(f"--ambient must be within {lo:g}..{hi:g} degC, got {value!r}")


def out_path(text: str) -> Path:
    out = Path(text)
    if not out.parent.is_dir():
        raise UserError(f"--out: directory {str(out.parent)!r} does not exist")
    return out


def excursions(voltage_v: np.ndarray) -> int:
    """Samples outside the cell's voltage limits (the solver runs wider, see `dfn`)."""
    return int(np.count_nonzero((voltage_v < ref.VOLTAGE_MIN_V) | (voltage_v > ref.VOLTAGE_MAX_V)))


def request_key(fields: dict[str, Any], model: str, physics: str, pybamm_version: str) -> str:
    """The cache key of a request: its `fields`, the model, the parameter version, PyBaMM's
    version, and a parameterisation other than `base` by its name and factors (`base`
    keeps the keys its files were cached under before there were others)."""
    ph = PHYSICS[physics]
    if not ph.is_base:
        fields = {**fields, "physics": {"name": ph.name, **ph.factors()}}
    return cache_key(
        {**fields, "model": model, "version": ref.PARAMETER_VERSION, "pybamm": pybamm_version}
    )


def solve_cached(
    args: argparse.Namespace,
    out: Path,
    fields: dict[str, Any],
    solve: Callable[[], dfn.ReferenceRun],
    what: str,
    output: Callable[[dfn.ReferenceRun], tuple[Writer, dict[str, np.ndarray]]],
) -> tuple[dfn.ReferenceRun, float] | None:
    """Copy `out` from the cache, or solve, write and cache it; None when cached.

    The cache key is `request_key`'s.
    A solver failure is a one-line error naming `what`. Returns (run, solve seconds).
    """
    key = request_key(fields, args.model, args.physics, require_pybamm())
    if not args.no_cache:
        try:
            cached = copy_from_cache(key, out)
        except OSError as exc:
            raise UserError(f"{out}: cannot write ({exc.strerror})") from None
        if cached is not None:
            print(f"{out}: copied from cache {cached}")
            return None
    t0 = time.perf_counter()
    try:
        run = solve()
    except RuntimeError as exc:
        raise UserError(f"{what}: {exc}") from None
    seconds = time.perf_counter() - t0
    writer, table = output(run)
    try:
        writer(out, table)
    except OSError as exc:
        raise UserError(f"{out}: cannot write ({exc.strerror})") from None
    note = store_in_cache(key, out)
    if note:
        print(f"note: {note}")
    return run, seconds
