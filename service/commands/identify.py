"""`packtherm identify HPPC.csv [...] --out cell.yaml [--report DIR]`: TECM parameters from HPPC logs.

One log per ambient temperature (HPPC CSV: time_s,current_a,voltage_v,temp_c,ambient_c,soc_pct). Writes a cell-parameter file in
the format of `models/cell_params.py` with its provenance (command, data files and their
SHA-256, date); `--report DIR` adds report.json (every pulse's fit, R^2 and RMSE, failed
pulses, filled nodes, OCV points) and PNGs: R0, R1, R2, C1, C2 against SOC for each
temperature and current (like the paper's Figs. 4-6) and the OCV curve (Fig. 7).
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters, save_cell_parameters
from packtherm.drivers.csv_log import LogFormatError, read_hppc_log
from packtherm.models.cell.params import RC_NAMES, CellParameters
from packtherm.models.identification.identify import (
    OCV_METHODS,
    Identification,
    IdentificationError,
    identify_cell,
)
from packtherm.models.identification.ocv import SOC_LAG_25C_S, SOC_LAG_Q10
from packtherm.models.identification.ocv_curve import DEFAULT_OCV_METHOD
from packtherm.models.protocols.hppc_log import HppcLog
from packtherm.service.errors import UserError

LABELS = {
    "r0_ohm": ("R0", "mOhm", 1e3),
    "r1_ohm": ("R1", "mOhm", 1e3),
    "r2_ohm": ("R2", "mOhm", 1e3),
    "c1_f": ("C1", "kF", 1e-3),
    "c2_f": ("C2", "kF", 1e-3),
}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("hppc", nargs="+", metavar="HPPC.csv", help="HPPC logs, one per ambient")
    p.add_argument("--out", required=True, metavar="CELL.yaml", help="cell-parameter file to write")
    p.add_argument("--report", metavar="DIR", help="write report.json and PNGs here")
    p.add_argument(
        "--base",
        metavar="CELL.yaml",
        help=f"cell whose mass, heat capacity and voltage limits are kept (default: bundled {DEFAULT_CELL})",
    )
    p.add_argument(
        "--current-dependence",
        choices=("butler_volmer", "table"),
        default="butler_volmer",
        help="how R depends on |I| (default: Butler-Volmer fit; table: clamped table)",
    )
    p.add_argument(
        "--ocv-test",
        nargs="+",
        default=[],
        metavar="OCV.csv",
        help="low-rate pseudo-OCV tests (packtherm reference ocv; HPPC CSV format), one per "
        "ambient: OCV(SOC) at that temperature is the mean of their discharge and charge voltage",
    )
    p.add_argument(
        "--ocv-method",
        choices=OCV_METHODS,
        default=DEFAULT_OCV_METHOD,
        help="OCV between the rested points (default soc-steps: the SOC steps' pseudo-OCV; "
        "hybrid: a shape-preserving interpolation, the SOC step where it cannot describe "
        "the curve; pchip; linear)",
    )
    p.add_argument(
        "--soc-lag-s",
        type=float,
        default=SOC_LAG_25C_S,
        metavar="S",
        help="time constant at 25 degC by which the particles' surface SOC runs ahead of the "
        f"bulk in a SOC step, corrected for in its pseudo-OCV (default {SOC_LAG_25C_S:g}, "
        f"x{SOC_LAG_Q10:g} per 10 K colder, measured on the physics reference cell; 0: none)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="processes fitting the logs (default: one per log, at most one per CPU)",
    )
    p.add_argument("--name", help="name written into the file (default: the output's stem)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise UserError(f"--jobs must be at least 1, got {args.jobs}")
    if not (math.isfinite(args.soc_lag_s) and args.soc_lag_s >= 0.0):
        raise UserError(f"--soc-lag-s must be a number of seconds >= 0, got {args.soc_lag_s:g}")
    t0 = time.perf_counter()
    base = load_cell_parameters(args.base or bundled(DEFAULT_CELL))
    logs: list[HppcLog] = []
    ocv_tests: list[HppcLog] = []
    for paths, into in ((args.hppc, logs), (args.ocv_test, ocv_tests)):
        for path in paths:
            try:
                into.append(HppcLog.from_table(str(path), read_hppc_log(path)))
            except LogFormatError as exc:
                raise UserError(str(exc)) from None
    out = Path(args.out)
    provenance = {
        "command": "packtherm identify "
        + " ".join(args.hppc)
        + f" --out {args.out}"
        + f" --current-dependence {args.current_dependence}"
        + (f" --ocv-method {args.ocv_method}" if args.ocv_method != DEFAULT_OCV_METHOD else "")
        + (f" --soc-lag-s {args.soc_lag_s:g}" if args.soc_lag_s != SOC_LAG_25C_S else "")
        + (f" --base {args.base}" if args.base else "")
        + (" --ocv-test " + " ".join(args.ocv_test) if args.ocv_test else ""),
        "data": [
            {"file": str(p), "sha256": _sha256(Path(p))} for p in [*args.hppc, *args.ocv_test]
        ],
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
    meta = {
        "description": f"Identified from HPPC data by packtherm identify ({len(logs)} file(s)); "
        f"mass, heat capacity and voltage limits from {args.base or DEFAULT_CELL}.",
        "provenance": provenance,
    }
    t_read = time.perf_counter() - t0
    jobs = args.jobs or min(len(logs), os.cpu_count() or 1)
    try:
        if jobs > 1 and len(logs) > 1:
            with ProcessPoolExecutor(max_workers=min(jobs, len(logs))) as pool:
                result = _identify(args, logs, base, meta, ocv_tests, out, pool.map)
        else:
            result = _identify(args, logs, base, meta, ocv_tests, out, map)
    except IdentificationError as exc:
        raise UserError(str(exc)) from None
    save_cell_parameters(result.cell, out)
    timing = result.report["timing"]
    timing.update(read_s=t_read, processes=min(jobs, len(logs)))
    timing["total_s"] = time.perf_counter() - t0
    s = result.report["summary"]
    print(
        f"wrote {out}: {len(result.cell.soc_axis)} SOC x {len(result.cell.temp_axis_c)} T x "
        f"{len(result.cell.current_axis_a)} I, {s['pulses']} pulses "
        f"({s['pulses_failed']} failed: RC filled, R0 kept), min R^2 {s['min_r_squared']:.6f}, "
        f"max RMSE {s['max_rmse_v'] * 1e3:.3f} mV, capacity {s['capacity_ah']:.3f} Ah; "
        f"{timing['total_s']:.1f} s ({timing['processes']} process"
        f"{'es' if timing['processes'] > 1 else ''})"
    )
    for name, proto in result.report["protocol"].items():
        print(f"  {name}: {_protocol_line(proto)}")
    for temp, t in result.report["ocv"]["ocv_tests"].items():
        print(
            f"  OCV test {t['file']} at {float(temp):g} °C: SOC {t['soc_range'][0]:.2f}-"
            f"{t['soc_range'][1]:.2f}, minus rested OCV mean {t['vs_rested_mean_v'] * 1e3:+.2f} mV, "
            f"max |{t['vs_rested_max_abs_v'] * 1e3:.2f}| mV, max half-gap "
            f"{t['max_half_gap_v'] * 1e3:.2f} mV"
        )
    if args.report:
        write_report(result, Path(args.report), provenance)
        print(f"report in {args.report}")
    return 0


def _identify(args, logs, base, meta, ocv_tests, out, map_fn) -> Identification:
    return identify_cell(
        logs,
        base,
        args.current_dependence,
        name=args.name or out.stem,
        metadata=meta,
        ocv_tests=ocv_tests,
        ocv_method=args.ocv_method,
        map_fn=map_fn,
        soc_lag_25c_s=args.soc_lag_s,
    )


def _protocol_line(p: dict[str, Any]) -> str:
    """One line on the protocol a log was found to follow."""
    rates = lambda xs: "/".join(f"{x:g}" for x in xs) or "none"  # noqa: E731
    num = lambda x, f="g": "-" if x is None else format(x, f)  # noqa: E731
    return (
        f"starts with {p['starts_with']}; {p['levels']} levels, SOC step "
        f"{num(p['soc_step'], '.3f')}; pulses {num(p['pulse_s'])} s (discharge "
        f"{rates(p['discharge_pulse_c_rates'])}C, charge {rates(p['charge_pulse_c_rates'])}C), "
        f"rests {num(p['pulse_rest_s'])} s, relaxations {num(p['relaxation_s'])} s, SOC steps "
        f"at {rates(p['soc_step_c_rates'])}C; logged every {num(p['sample_s'])} s"
        + (f" ({p['thinned']})" if p["thinned"] else "")
    )


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _clean(x: Any) -> Any:
    """JSON-safe: numpy scalars to float, NaN to null."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_report(result: Identification, out_dir: Path, provenance: dict[str, Any]) -> None:
    """report.json plus one PNG per parameter and the OCV curve."""
    out_dir.mkdir(parents=True, exist_ok=True)
    report = dict(result.report, provenance=provenance)
    (out_dir / "report.json").write_text(json.dumps(_clean(report), indent=1) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cell = result.cell
    pulses = result.report["pulses"]
    for key in RC_NAMES:
        _surface_plot(plt, cell, pulses, key, out_dir / f"{key.split('_')[0]}_vs_soc.png")
    _ocv_plot(plt, cell, result.report, out_dir / "ocv.png")


def _surface_plot(plt, cell: CellParameters, pulses, key: str, path: Path) -> None:
    name, unit, scale = LABELS[key]
    k = RC_NAMES.index(key)
    currents = cell.current_axis_a
    ncol = 2 if len(currents) > 1 else 1
    nrow = math.ceil(len(currents) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 3.6 * nrow), squeeze=False)
    soc = np.linspace(cell.soc_axis[0], cell.soc_axis[-1], 200)
    colors = plt.cm.coolwarm(np.linspace(0, 1, max(len(cell.temp_axis_c), 2)))
    for n, current in enumerate(currents):
        ax = axes[n // ncol][n % ncol]
        for b, temp in enumerate(cell.temp_axis_c):
            vals, _ = cell.rc_at_many(soc, np.full_like(soc, temp), np.full_like(soc, current))
            ax.plot(soc * 100, vals[:, k] * scale, color=colors[b], label=f"{temp:g} °C")
            obs = [
                p for p in pulses
                if p["current_class_a"] == current and abs(p["temp_c"] - temp) < 5.0
            ]  # fmt: skip
            ok = [p for p in obs if p["status"] == "ok"]
            bad = [p for p in obs if p["status"] != "ok"]
            s_key = "soc_r0" if key == "r0_ohm" else "soc"
            ax.plot([p[s_key] * 100 for p in ok], [p[key] * scale for p in ok], ".",
                    color=colors[b], ms=5)  # fmt: skip
            if bad:
                ax.plot([p[s_key] * 100 for p in bad], [p[key] * scale for p in bad], "x",
                        color="k", ms=6, label="failed pulse" if b == 0 else None)  # fmt: skip
        ax.set_title(f"({chr(97 + n)}) |I| = {current:.3g} A")
        ax.set_xlabel("SOC (%)")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for n in range(len(currents), nrow * ncol):
        axes[n // ncol][n % ncol].axis("off")
    fig.suptitle(f"Identified {name} vs SOC (lines: {cell.current_dependence} model, dots: pulses)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _ocv_plot(plt, cell: CellParameters, report, path: Path) -> None:
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    colors = plt.cm.coolwarm(np.linspace(0, 1, max(len(cell.ocv_temp_axis_c), 2)))
    for b, temp in enumerate(cell.ocv_temp_axis_c):
        ax.plot(cell.ocv_soc_axis * 100, cell.ocv_v[:, b], color=colors[b], label=f"{temp:g} °C")
        rested = report["ocv"]["rested"].get(str(float(temp)), [])
        filled = report["ocv"]["filled_from_soc_steps"].get(str(float(temp)), [])
        ax.plot([s * 100 for s, _ in rested], [v for _, v in rested], "o", color=colors[b],
                ms=4, label="rested" if b == 0 else None)  # fmt: skip
        ax.plot([s * 100 for s, _ in filled], [v for _, v in filled], "x", color=colors[b],
                ms=4, label="from SOC steps" if b == 0 else None)  # fmt: skip
        test = report["ocv"]["ocv_tests"].get(str(float(temp)))
        if test:
            pts = test["points"][::5]
            ax.plot([s * 100 for s, _ in pts], [v for _, v in pts], "+", color=colors[b],
                    ms=4, label="OCV test" if b == 0 else None)  # fmt: skip
    ax.set_xlabel("SOC (%)")
    ax.set_ylabel("OCV (V)")
    ax.set_title("OCV(SOC, T)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax2.plot(cell.ocv_soc_axis * 100, cell.docv_dt_v_per_k * 1e3, "k.-")
    ax2.set_xlabel("SOC (%)")
    ax2.set_ylabel("dOCV/dT (mV/K)")
    ax2.set_title(f"Entropic coefficient ({report['ocv']['docv_dt']})", fontsize=9)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
