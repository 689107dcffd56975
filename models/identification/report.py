"""The identification report: every pulse's values and fit quality, every level, the
grid, the filled nodes and the points that set the OCV (written as report.json)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from numpy.typing import NDArray

from .log_fit import LogFits
from .ocv_curve import OcvCurve, RestedOcv
from .rc_tables import GridAxes

SCHEMA = "packtherm.identify-report/1"


@dataclass(frozen=True)
class RcResult:
    """The RC tables of an identification and how they were made."""

    tables: dict[str, NDArray]
    filled_nodes: list[dict[str, Any]]
    butler_volmer: dict[str, NDArray]
    butler_volmer_residual: dict[str, float]


@dataclass(frozen=True)
class Capacity:
    ah: float
    source: str


def build_report(
    per_log: Sequence[LogFits],
    axes: GridAxes,
    rc: RcResult,
    rested: RestedOcv,
    ocv: OcvCurve,
    capacity: Capacity,
    current_dependence: str,
) -> dict[str, Any]:
    """The report as a JSON-able dict (numpy scalars and NaN are cleaned by the writer)."""
    pulses = axes.pulses
    ok = [p for _, p in pulses if p.ok]
    summary = {
        "files": [pl.log.name for pl in per_log],
        "temperatures_c": axes.temp_c.tolist(),
        "pulses": len(pulses),
        "pulses_failed": len(pulses) - len(ok),
        "min_r_squared": min((p.r_squared for p in ok), default=float("nan")),
        "max_rmse_v": max((p.rmse_v for p in ok), default=float("nan")),
        "nodes_filled": len(rc.filled_nodes),
        "capacity_ah": capacity.ah,
    }
    return {
        "schema": SCHEMA,
        "summary": summary,
        "capacity_ah": capacity.ah,
        "capacity_source": capacity.source,
        "current_dependence": current_dependence,
        "grid": {
            "soc": axes.soc.tolist(),
            "temp_c": axes.temp_c.tolist(),
            "current_a": axes.current_a.tolist(),
        },
        "files": [
            {
                "file": pl.log.name,
                "ambient_c": pl.temp_c,
                "levels": len(pl.fits),
                "skipped": pl.skipped,
            }
            for pl in per_log
        ],
        "levels": _level_rows(per_log),
        "pulses": _pulse_rows(axes),
        "filled_nodes": rc.filled_nodes,
        "butler_volmer_max_rel_residual": rc.butler_volmer_residual,
        "ocv": {
            "method": ocv.method,
            "set_by": {str(t): rows for t, rows in (ocv.intervals or {}).items()},
            "rested": {str(t): sorted(v) for t, v in rested.points.items()},
            "rested_temperature_note": "rested OCV regressed on the cell temperature at rest "
            "and evaluated at the grid temperatures",
            "filled_from_soc_steps": {str(t): sorted(v) for t, v in ocv.fill.items()},
            "docv_dt": ocv.docv_note,
            "ocv_tests": {
                str(t): {k: v for k, v in sw.items() if k not in ("soc", "ocv_v", "half_gap_v")}
                | {"points": list(zip(sw["soc"].tolist(), sw["ocv_v"].tolist(), strict=True))}
                for t, sw in ocv.sweeps.items()
            },
        },
    }


def _pulse_rows(axes: GridAxes) -> list[dict[str, Any]]:
    rows = []
    for pl, p in axes.pulses:
        row = dataclasses.asdict(p)
        row.pop("index")
        row.update(
            file=pl.log.name,
            data_row=pl.data_row(p.index),
            current_class_a=float(axes.current_a[axes.current_class(p)]),
        )
        row["status"] = (
            "ok" if p.ok else "failed (RC filled by interpolation, R0 from its edges kept)"
        )
        rows.append(row)
    return rows


def _level_rows(per_log: Sequence[LogFits]) -> list[dict[str, Any]]:
    return [
        {
            "file": pl.log.name,
            "soc": f.soc0,
            "temp_c": f.temp_c,
            "ocv_v": f.ocv0_v,
            "tau1_rest_s": f.tau1_rest_s,
            "tau2_rest_s": f.tau2_rest_s,
            "r2_rest_ohm": f.r2_rest_ohm,
            "rmse_v": f.rmse_v,
            "ocv_slope_below_v": f.k_below_v,
            "ocv_slope_above_v": f.k_above_v,
            "problems": f.problems,
            "notes": f.notes,
        }
        for pl in per_log
        for f in pl.fits
    ]
