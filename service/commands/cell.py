"""`packtherm cell FILE`: validate a cell-parameter file and print what it holds."""

from __future__ import annotations

import argparse

from packtherm.deploy import bundled
from packtherm.models.cell.params import load_cell_parameters

DEFAULT_CELL = "cells/lfp-20ah.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cell", help="validate a cell-parameter file and summarise it")
    p.add_argument("file", nargs="?", help=f"cell YAML (default: bundled {DEFAULT_CELL})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = args.file or bundled(DEFAULT_CELL)
    cell = load_cell_parameters(path)
    print(f"{path}: valid ({cell.name})")
    print(
        f"  capacity {cell.capacity_ah} Ah, {cell.voltage_min_v}-{cell.voltage_max_v} V, "
        f"m c = {cell.thermal_mass_j_per_k:.1f} J/K"
    )
    print(
        f"  grid: SOC {cell.soc_axis.min():g}-{cell.soc_axis.max():g}, "
        f"{cell.temp_axis_c.min():g}-{cell.temp_axis_c.max():g} C, "
        f"{cell.current_axis_a.min():g}-{cell.current_axis_a.max():g} A; "
        f"current dependence: {cell.current_dependence}"
    )
    print("  at 25 C, SOC 0.5:")
    for i_a in cell.current_axis_a:
        (r0, r1, r2, c1, c2), _ = cell.rc_at(0.5, 25.0, float(i_a))
        print(
            f"    |I| = {i_a:5.1f} A: R0 {r0 * 1e3:.3f}  R1 {r1 * 1e3:.3f}  R2 {r2 * 1e3:.3f} mOhm"
            f"  tau1 {r1 * c1:.1f} s  tau2 {r2 * c2:.1f} s"
        )
    return 0
