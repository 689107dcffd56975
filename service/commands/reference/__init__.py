"""`packtherm reference hppc|ocv|drive|sanity`: data from the independent physics cell.

The physics cell is PyBaMM's DFN (`packtherm.models.reference`; needs the `reference`
extra). Each subcommand is one module here; solved files are cached
(`packtherm.service.offline.reference_cache`).
"""

from __future__ import annotations

import argparse

from packtherm.service.commands.reference import drive, hppc, ocv, sanity

SUBCOMMANDS = (hppc, ocv, drive, sanity)


def configure(p: argparse.ArgumentParser) -> None:
    p.set_defaults(needs=("pybamm",))  # every subcommand solves the physics cell
    rsub = p.add_subparsers(dest="reference_command", metavar="WHAT", required=True)
    for module in SUBCOMMANDS:
        module.register(rsub)
