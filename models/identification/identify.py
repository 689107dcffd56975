"""Identify TECM cell parameters from HPPC logs (paper section 2.1, eq. 1-4 and Figs. 4-7).

Pipeline: each log is segmented into levels of pulses and rests and every level is fitted
(`log_fit`, `level_fit`), giving R0 (instantaneous step), R1/C1 (fast branch) and C2 with
R2 = tau2/C2 (slow branch) per pulse, and the rested OCV; pulses are grouped by |current|
into the current axis and mapped onto the SOC x temperature grid through the TECM's own
bilinear interpolation (`rc_tables`), the fast branch first at every node; the current
dependence is kept as a table or fitted with the Butler-Volmer shape per SOC x T;
OCV(SOC, T) comes from the rested points, filled between them from the SOC-step
discharges (`ocv_curve`), and dOCV/dT from OCV across the temperatures. Failed pulses
are left out and their nodes filled by interpolation (their R0, measured at the edges,
is kept); everything that happened goes into the report (`report`), with the protocol
each log was found to follow (`protocol`: nothing about it is configured).

The logs are fitted independently (`fit_logs`); a caller may pass a parallel `map`
(the command line runs one process per log on a multi-core machine), which gives the
same numbers as the serial one.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from ..cell.params import CellParameters
from ..protocols.hppc_log import HppcLog
from .arrhenius_nodes import round_kept_positive, with_arrhenius_nodes
from .level_types import FitSettings
from .log_fit import LogFits, fit_log
from .ocv import SOC_LAG_25C_S, SOC_LAG_Q10
from .ocv_curve import DEFAULT_OCV_METHOD, OCV_METHODS, SOC_STEP_METHODS, ocv_curve, rested_ocv
from .protocol import detect_protocol
from .rc_tables import GridAxes, butler_volmer_tables, grid_axes, order_branches, rc_tables
from .report import Capacity, RcResult, build_report
from .segments import IdentificationError
from .soc_nodes import with_soc_nodes

__all__ = [
    "CURRENT_DEPENDENCES",
    "OCV_METHODS",
    "Identification",
    "IdentificationError",
    "fit_logs",
    "identify_cell",
]

CURRENT_DEPENDENCES = ("butler_volmer", "table")
MapFn = Callable[..., Iterable[Any]]  # as the builtin map(function, *iterables)


@dataclass
class Identification:
    """The identified parameter set and the report of how it was obtained."""

    cell: CellParameters
    report: dict[str, Any]


def fit_logs(logs: Sequence[HppcLog], settings: FitSettings, map_fn: MapFn = map) -> list[LogFits]:
    """Each log fitted on its own (`log_fit.fit_log`), through `map_fn` (e.g. a process
    pool's map); BLAS limited to one thread in whichever process fits."""
    return list(map_fn(_fit_one, logs, itertools.repeat(settings, len(logs))))


def _fit_one(log: HppcLog, settings: FitSettings) -> LogFits:
    # thousands of small least-squares problems: BLAS threads only contend (on a loaded
    # 2-core machine one temperature took 80 s with OpenBLAS's default threads, 20 s with one)
    with threadpool_limits(limits=1, user_api="blas"):
        return fit_log(log, settings)


def identify_cell(
    logs: Sequence[HppcLog],
    base: CellParameters,
    current_dependence: str = "butler_volmer",
    settings: FitSettings | None = None,
    name: str = "identified",
    metadata: Mapping[str, Any] | None = None,
    ocv_tests: Sequence[HppcLog] = (),
    ocv_method: str = DEFAULT_OCV_METHOD,
    map_fn: MapFn = map,
    soc_lag_25c_s: float = SOC_LAG_25C_S,
) -> Identification:
    """Identify a cell from HPPC logs; `base` supplies what HPPC cannot (mass, heat
    capacity, voltage limits, nominal voltage). `ocv_tests` (low-rate discharge then
    charge, `protocols.low_rate_ocv`) give OCV(SOC) at their temperatures instead of the
    SOC-step fill; each must be at one of the HPPC logs' ambient temperatures.
    `ocv_method` sets the OCV between the rested points (`ocv_curve.OCV_METHODS`);
    `map_fn` maps the per-log fits (`fit_logs`); `soc_lag_25c_s` is the surface-bulk SOC
    lag the SOC-step fill corrects for (`ocv.pseudo_ocv`, 0: none)."""
    if current_dependence not in CURRENT_DEPENDENCES:
        raise ValueError(f"current_dependence must be one of {', '.join(CURRENT_DEPENDENCES)}")
    if ocv_method not in OCV_METHODS:
        raise ValueError(f"ocv_method must be one of {', '.join(OCV_METHODS)}")
    if not (math.isfinite(soc_lag_25c_s) and soc_lag_25c_s >= 0.0):
        raise ValueError(f"soc_lag_25c_s must be a number >= 0, got {soc_lag_25c_s}")
    settings = settings or FitSettings()
    t0 = time.perf_counter()
    per_log = fit_logs(logs, settings, map_fn)
    t1 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        result = _identify(logs, per_log, base, current_dependence, name, metadata, ocv_tests,
                           ocv_method, soc_lag_25c_s)  # fmt: skip
    result.report["timing"] = {"fit_logs_s": t1 - t0, "tables_ocv_s": time.perf_counter() - t1}
    return result


def _identify(
    logs: Sequence[HppcLog],
    per_log: list[LogFits],
    base: CellParameters,
    current_dependence: str,
    name: str,
    metadata: Mapping[str, Any] | None,
    ocv_tests: Sequence[HppcLog],
    ocv_method: str,
    soc_lag_25c_s: float,
) -> Identification:
    axes = grid_axes(per_log)
    rc, swapped = _rc_result(axes, current_dependence)
    capacity = _capacity(logs, base.capacity_ah)
    rested = rested_ocv(per_log, axes)

    def make_cell(rc, ocv_axis, ocv_temps, ocv_v, docv, meta) -> CellParameters:
        """The parameter set: identified tables and OCV, the base cell's datasheet scalars."""
        return CellParameters(
            name=name, capacity_ah=capacity.ah, nominal_voltage_v=base.nominal_voltage_v,
            voltage_min_v=base.voltage_min_v, voltage_max_v=base.voltage_max_v,
            mass_kg=base.mass_kg, specific_heat_j_per_kgk=base.specific_heat_j_per_kgk,
            soc_axis=axes.soc, temp_axis_c=axes.temp_c, current_axis_a=axes.current_a,
            current_dependence=current_dependence,
            tables={k: round_kept_positive(v) for k, v in rc.tables.items()},
            butler_volmer={k: round_kept_positive(v) for k, v in rc.butler_volmer.items()},
            ocv_soc_axis=ocv_axis, ocv_temp_axis_c=ocv_temps, ocv_v=ocv_v,
            docv_dt_v_per_k=docv, metadata=dict(meta),
        )  # fmt: skip

    # the SOC-step fill removes the overpotential of the TECM identified so far, with R0
    # from the pulses' end edges: a SOC step's minutes of current see the surface after
    # current has flowed, as a pulse's end edge does, not the rested one of its start
    # edge (coarse-steps, 15 C, SOC 0.9: the mean edge put the OCV 2.7 mV high)
    sustained = _with_end_edge_r0(axes, rc, current_dependence)
    provisional = make_cell(
        sustained, axes.soc, axes.temp_c, rested.nodes_v, rested.docv_dt_v_per_k, {}
    )
    lookup = lambda s, t, i: provisional.rc_at_many(s, t, i)[0]  # noqa: E731
    curve = ocv_curve(per_log, axes, rested, lookup, ocv_tests, ocv_method, soc_lag_25c_s)
    report = build_report(per_log, axes, rc, rested, curve, capacity, current_dependence)
    report["protocol"] = {pl.log.name: detect_protocol(pl, capacity.ah) for pl in per_log}
    report["ocv"]["soc_lag"] = {
        "tau_25c_s": soc_lag_25c_s,
        "q10": SOC_LAG_Q10,
        "used": ocv_method in SOC_STEP_METHODS and soc_lag_25c_s > 0,
        "about": "the SOC-step pseudo-OCV is placed at the particles' surface SOC, which "
        "runs ahead of the bulk by a first-order lag of tau (x q10 per 10 K colder)",
    }
    if ocv_method in SOC_STEP_METHODS:
        report["ocv"]["soc_step_r0"] = (
            "the SOC-step pseudo-OCV removes R0 of the pulses' end edges (the surface after "
            "current has flowed); the cell keeps the mean of both edges"
        )
    meta = dict(metadata or {})
    meta.setdefault("identification", report["summary"])
    cell = make_cell(
        rc,
        curve.soc,
        curve.temp_c,
        np.round(curve.ocv_v, 6),
        np.round(curve.docv_dt_v_per_k, 9),
        meta,
    )
    cell = with_arrhenius_nodes(with_soc_nodes(cell))
    report["grid"]["branches_swapped"] = swapped
    report["grid"]["temp_c_written"] = cell.temp_axis_c.tolist()
    report["grid"]["soc_written"] = cell.soc_axis.tolist()
    report["grid"]["soc_nodes"] = (
        "the HPPC levels, and between them nodes on a monotone cubic (PCHIP) of ln R through "
        "the levels, so the TECM's linear interpolation follows their bend"
    )
    report["grid"]["temp_nodes"] = (
        "tested temperatures, and between them nodes on the Arrhenius curve (ln R linear in "
        "1/T) through each pair of neighbours, so the TECM's linear interpolation follows it"
    )
    return Identification(cell, report)


def _rc_result(axes: GridAxes, current_dependence: str) -> tuple[RcResult, list[dict[str, float]]]:
    """The RC tables, the fast branch first, and their Butler-Volmer fit; and the nodes
    whose branches were swapped."""
    tables, filled_nodes = rc_tables(axes)
    swapped = order_branches(tables, axes)
    bv: dict[str, Any] = {}
    bv_residual: dict[str, Any] = {}
    if current_dependence == "butler_volmer":
        bv, bv_residual = butler_volmer_tables(axes, tables)
    return RcResult(tables, filled_nodes, bv, bv_residual), swapped


def _with_end_edge_r0(axes: GridAxes, rc: RcResult, current_dependence: str) -> RcResult:
    """`rc` with R0 from the pulses' end edges alone (the branches' order does not touch
    R0, and only R0's Butler-Volmer fit is redone)."""
    r0_end = rc_tables(axes, r0_edge="end", keys=("r0_ohm",))[0]
    tables = {**rc.tables, **r0_end}
    bv = dict(rc.butler_volmer)
    if current_dependence == "butler_volmer":
        refit = butler_volmer_tables(axes, tables, ("r0",))[0]
        bv.update({k: v for k, v in refit.items() if k.startswith("r0_")})
    return RcResult(tables, rc.filled_nodes, bv, rc.butler_volmer_residual)


def _capacity(logs: Sequence[HppcLog], fallback: float) -> Capacity:
    """Capacity from the coulomb count against the logged SOC, else the base cell's."""
    caps = []
    for log in logs:
        if np.ptp(log.soc_pct) < 1.0:
            continue
        dt = np.diff(log.time_s)
        ah = np.concatenate([[0.0], np.cumsum(0.5 * (log.current_a[1:] + log.current_a[:-1]) * dt)])
        slope = np.polyfit(ah / 3600.0, log.soc_pct, 1)[0]
        caps.append(-100.0 / slope)
    if not caps:
        return Capacity(fallback, "soc_pct does not change: capacity taken from the base cell")
    return Capacity(float(np.mean(caps)), "coulomb count of current_a against soc_pct")
