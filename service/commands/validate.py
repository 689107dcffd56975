"""`packtherm validate DRIVE.csv [...] --cell CELL.yaml --pack 160S20P --out DIR`.

Runs the TECM on each drive log's measured pack current (cell current = current /
parallel), with the log's ambient_c as the ambient and the log's first SOC and
temperature as the rested initial state, and compares the cell voltage (log voltage /
series) and the temperature with the log's. DIR/report.json holds, per file and over all
files, voltage_mae_v, voltage_rmse_v, voltage_max_abs_v, temp_mae_k, temp_rmse_k,
temp_max_abs_k and the logged temp_rise_k; one PNG per file shows measured against model
and the error (and, when the logged temperature is quantised, e.g. a CAN signal's 0.5 degC,
its resolution: most of a small temperature error is then that rounding). Where the model
left the cell's parameter grid is said once and kept in report.json (grid_excursions). This
is how a user checks a parameter set against their own drives.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import LogFormatError, read_drive_log
from packtherm.models.cell.accuracy import compare, error_metrics
from packtherm.models.cell.excursions import GridExcursions
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.service.errors import UserError
from packtherm.service.offline.notes import warn_grid

QUANTISED_K = (
    0.05  # a smallest step between distinct logged temperatures this large is a resolution
)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("drives", nargs="+", metavar="DRIVE.csv", help="drive logs (drive-log CSV)")
    p.add_argument("--cell", help=f"cell YAML (default: bundled {DEFAULT_CELL})")
    p.add_argument("--pack", default="160S20P", help="pack layout, e.g. 160S20P (default)")
    p.add_argument(
        "--cooling", type=float, default=0.0, metavar="W_PER_K",
        help="hA per cell towards the ambient (default 0: insulated)",
    )  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="directory for report.json and PNGs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        pack = PackLayout.parse(args.pack)
    except ValueError as exc:
        raise UserError(f"--pack: {exc}") from None
    if not (math.isfinite(args.cooling) and args.cooling >= 0):
        raise UserError(f"--cooling: must be >= 0 W/K and finite, got {args.cooling:g}")
    # a bad cell file is a CellParameterError that names the file and the field
    tecm = Tecm(load_cell_parameters(args.cell or bundled(DEFAULT_CELL)), pack, args.cooling)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files, v_err, t_err = [], [], []
    grid = GridExcursions(tecm.cell)
    for path in args.drives:
        try:
            log = read_drive_log(path)
        except LogFormatError as exc:
            raise UserError(str(exc)) from None
        file_grid = GridExcursions(tecm.cell)
        metrics, v_model, t_model = compare(tecm, log, file_grid)
        grid.merge(file_grid)
        step_k = resolution(log["temp_c"])
        png = out / f"{Path(path).stem}.png"
        _plot(log, pack, v_model, t_model, png, Path(path).name, step_k)
        files.append(
            {
                "file": str(path),
                **metrics,
                "temp_resolution_k": step_k,
                "grid_excursions": file_grid.to_dict(),
                "plot": png.name,
            }
        )
        v_err.append(v_model - log["voltage_v"] / pack.series)
        t_err.append(t_model - log["temp_c"])
        print(
            f"{path}: voltage MAE {metrics['voltage_mae_v'] * 1e3:.2f} mV, RMSE "
            f"{metrics['voltage_rmse_v'] * 1e3:.2f} mV, max {metrics['voltage_max_abs_v'] * 1e3:.2f}"
            f" mV; temperature max error {metrics['temp_max_abs_k']:.3f} K "
            f"(rise {metrics['temp_rise_k']:.2f} K)"
        )
    overall = error_metrics(
        np.concatenate(v_err), np.concatenate(t_err), max(f["temp_rise_k"] for f in files)
    )
    report = {
        "schema": "packtherm.validate-report/1",
        "cell": args.cell or DEFAULT_CELL,
        "pack": str(pack),
        "cooling_w_per_k": args.cooling,
        "voltage": "per cell (pack voltage / series)",
        "files": files,
        "overall": {**overall, "grid_excursions": grid.to_dict()},
    }
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"report in {out / 'report.json'}")
    warn_grid(args.command, grid)
    return 0


def resolution(values: np.ndarray) -> float | None:
    """The logged signal's resolution if it is quantised: the smallest step between its
    distinct values, when that is at least QUANTISED_K (a CAN signal's 0.5 degC, a 1 degC
    sensor); None for a finely resolved or constant signal."""
    distinct = np.unique(values[np.isfinite(values)])
    if distinct.size < 2:
        return None
    step = float(np.min(np.diff(distinct)))
    return step if step >= QUANTISED_K else None


def _plot(
    log, pack: PackLayout, v_model, t_model, path: Path, title: str, step_k: float | None
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["time_s"] / 60.0
    v_meas = log["voltage_v"] / pack.series
    fig, ax = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
    ax[0][0].plot(t, v_meas, "k", lw=1, label="measured")
    ax[0][0].plot(t, v_model, "C1", lw=1, label="TECM")
    ax[0][0].set_ylabel("cell voltage (V)")
    ax[1][0].plot(t, (v_model - v_meas) * 1e3, "C3", lw=0.8)
    ax[1][0].set_ylabel("voltage error, model - measured (mV)")
    ax[0][1].plot(t, log["temp_c"], "k", lw=1, label="measured")
    ax[0][1].plot(t, t_model, "C1", lw=1, label="TECM")
    ax[0][1].plot(t, log["ambient_c"], "C0", lw=0.8, ls="--", label="ambient")
    ax[0][1].set_ylabel("temperature (°C)")
    ax[1][1].plot(t, t_model - log["temp_c"], "C3", lw=0.8)
    ax[1][1].set_ylabel("temperature error, model - measured (K)")
    if step_k is not None:
        ax[1][1].axhspan(-step_k / 2, step_k / 2, color="0.85", lw=0, zorder=0)
        ax[1][1].set_title(
            f"the logged temperature's resolution is {step_k:g} °C:\n"
            f"errors within ±{step_k / 2:g} K (shaded) are mostly its rounding",
            fontsize=8,
        )
    for a in ax.flat:
        a.grid(alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("time (min)")
    ax[0][0].legend(fontsize=8)
    ax[0][1].legend(fontsize=8)
    fig.suptitle(f"{title}: TECM vs log ({pack})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
