"""`packtherm reference hppc`: an HPPC test (`packtherm.models.protocols.hppc`, or a named
variant of `hppc_variants`) on the physics cell at one ambient temperature, written as an
HPPC CSV."""

from __future__ import annotations

import argparse

from packtherm.drivers.csv_log import write_hppc_log
from packtherm.models.protocols.hppc_variants import DEFAULT_VARIANT, VARIANTS
from packtherm.models.reference import dfn
from packtherm.models.reference import parameters as ref
from packtherm.service.commands.reference.common import (
    add_ambient_option,
    add_common_options,
    check_ambient,
    check_cooling,
    excursions,
    out_path,
    require_pybamm,
    solve_cached,
)


def register(rsub: argparse._SubParsersAction) -> None:
    h = rsub.add_parser("hppc", help="HPPC test of one cell at one ambient temperature")
    add_ambient_option(h)
    h.add_argument("--out", required=True, metavar="FILE.csv", help="HPPC CSV to write")
    h.add_argument(
        "--protocol",
        choices=tuple(VARIANTS),
        default=DEFAULT_VARIANT,
        help=f"named protocol (default {DEFAULT_VARIANT}: models/protocols/hppc.py; the "
        "others: models/protocols/hppc_variants.py); the chamber is --cooling",
    )
    add_common_options(h)
    h.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    require_pybamm()
    check_cooling(args.cooling)
    check_ambient(args.ambient)
    out = out_path(args.out)
    proto = VARIANTS[args.protocol].protocol
    # packtherm's own protocol keeps its every-sample solver stops (its committed and
    # cached files were made so); the variants stop at the current steps (`dfn.run_profile`)
    stops = "samples" if args.protocol == DEFAULT_VARIANT else "steps"
    fields = {"what": "hppc", "protocol": proto.cache_repr(), "ambient_c": args.ambient,
              "cooling_w_per_k": args.cooling}  # fmt: skip
    if stops != "samples":
        fields["stops"] = stops
    solved = solve_cached(
        args,
        out,
        fields,
        lambda: dfn.run_hppc(
            args.ambient, args.cooling, args.model, proto, stops, args.physics
        ),
        f"HPPC ({args.protocol}) at {args.ambient:g} degC",
        lambda run: (write_hppc_log, run.hppc_log(str(out)).to_table()),
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} HPPC ({args.protocol}, physics {args.physics}) at {args.ambient:g} °C, hA {args.cooling:g} W/K, "
        f"{run.time_s[-1] / 3600:.2f} h in {seconds:.1f} s; "
        f"{run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V "
        f"({excursions(run.voltage_v)} samples outside {ref.VOLTAGE_MIN_V}-{ref.VOLTAGE_MAX_V} V), "
        f"{run.temp_c.min():.2f}-{run.temp_c.max():.2f} °C, final SOC {run.soc[-1]:.3f}"
    )
    return 0
