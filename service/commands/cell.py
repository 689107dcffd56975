"""`packtherm cell FILE`: validate a cell-parameter file and print what it holds."""

from __future__ import annotations

import argparse

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.numbers import significant as sig


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", nargs="?", help=f"cell YAML (default: bundled {DEFAULT_CELL})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = args.file or bundled(DEFAULT_CELL)
    cell = load_cell_parameters(path)
    print(f"{path}: valid ({cell.name})")
    print(
        f"  capacity {sig(cell.capacity_ah)} Ah, {sig(cell.voltage_min_v)}-"
        f"{sig(cell.voltage_max_v)} V, m c = {sig(cell.thermal_mass_j_per_k)} J/K"
    )
    print(
        f"  grid: SOC {sig(cell.soc_axis.min())}-{sig(cell.soc_axis.max())}, "
        f"{sig(cell.temp_axis_c.min())}-{sig(cell.temp_axis_c.max())} °C, "
        f"{sig(cell.current_axis_a.min())}-{sig(cell.current_axis_a.max())} A; "
        f"current dependence: {cell.current_dependence}"
    )
    print("  at 25 °C, SOC 0.5:")
    for i_a in cell.current_axis_a:
        (r0, r1, r2, c1, c2), _ = cell.rc_at(0.5, 25.0, float(i_a))
        print(
            f"    |I| = {sig(i_a):>5} A: R0 {r0 * 1e3:.3f}  R1 {r1 * 1e3:.3f}  R2 {r2 * 1e3:.3f} mOhm"
            f"  tau1 {sig(r1 * c1, 3)} s  tau2 {sig(r2 * c2, 3)} s"
        )
    return 0
