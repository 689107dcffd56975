"""`packtherm reference ocv`: the low-rate pseudo-OCV test (discharge, rest, charge) of
`packtherm.models.protocols.low_rate_ocv` on the physics cell, written as an HPPC-format CSV."""

from __future__ import annotations

import argparse
import math

from packtherm.drivers.csv_log import write_hppc_log
from packtherm.models.protocols.low_rate_ocv import OcvTestProtocol
from packtherm.models.reference import dfn
from packtherm.service.commands.reference.common import (
    add_ambient_option,
    add_common_options,
    check_ambient,
    check_cooling,
    out_path,
    require_pybamm,
    solve_cached,
)
from packtherm.service.errors import UserError


def register(rsub: argparse._SubParsersAction) -> None:
    o = rsub.add_parser(
        "ocv", help="low-rate pseudo-OCV test (discharge, rest, charge) at one ambient"
    )
    add_ambient_option(o)
    o.add_argument("--out", required=True, metavar="FILE.csv", help="HPPC-format CSV to write")
    o.add_argument(
        "--rate", type=float, default=0.05, metavar="C", help="C-rate of both sweeps (default C/20)"
    )
    o.add_argument(
        "--sample", type=float, default=60.0, metavar="S", help="sample period in s (default 60)"
    )
    add_common_options(o)
    o.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    require_pybamm()
    check_cooling(args.cooling)
    check_ambient(args.ambient)
    if not (math.isfinite(args.sample) and 1.0 <= args.sample <= 600.0):
        raise UserError(f"--sample must be within 1..600 s, got {args.sample!r}")
    try:
        protocol = OcvTestProtocol(c_rate=args.rate)
    except ValueError as exc:
        raise UserError(f"--rate: {exc}") from None
    out = out_path(args.out)
    solved = solve_cached(
        args,
        out,
        {"what": "ocv", "protocol": repr(protocol), "sample_s": args.sample,
         "ambient_c": args.ambient, "cooling_w_per_k": args.cooling},
        lambda: dfn.run_ocv_test(
            args.ambient, args.cooling, args.model, protocol, args.sample, args.physics
        ),
        f"OCV test at {args.ambient:g} degC",
        lambda run: (write_hppc_log, run.hppc_log(str(out)).to_table()),
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} C/{1 / args.rate:g} OCV test (physics {args.physics}) at {args.ambient:g} °C, hA "
        f"{args.cooling:g} W/K, {run.time_s[-1] / 3600:.1f} h in {seconds:.1f} s; "
        f"{run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V, "
        f"{run.temp_c.min():.2f}-{run.temp_c.max():.2f} °C, SOC down to {run.soc.min():.3f}"
    )
    return 0
