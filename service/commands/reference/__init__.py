"""`packtherm reference hppc|ocv|drive|sanity`: data from the independent physics cell.

The physics cell is PyBaMM's DFN (`packtherm.models.reference`; needs the `reference`
extra). Each subcommand is one module here; solved files are cached
(`packtherm.service.reference_cache`).
"""

from __future__ import annotations

import argparse

from . import drive, hppc, ocv, sanity

SUBCOMMANDS = (hppc, ocv, drive, sanity)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reference",
        help="generate reference data from the PyBaMM physics cell (needs the 'reference' extra)",
    )
    rsub = p.add_subparsers(dest="reference_command", metavar="WHAT", required=True)
    for module in SUBCOMMANDS:
        module.register(rsub)
