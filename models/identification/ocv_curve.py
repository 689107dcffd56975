"""OCV(SOC, T) and dOCV/dT of an identification: which points set the curve, and how.

- Rested points: each level's rested OCV (its relaxation's asymptote), regressed on the
  cell's temperature at rest per SOC node (an insulated test warms the cell by ~10 K)
  and evaluated at the grid temperatures; their slope across temperature is dOCV/dT.
- Between them, the 1C SOC steps as pseudo-OCV tests (`ocv.pseudo_ocv`): the measured
  voltage plus the overpotential the provisional TECM predicts, tied to the rested points
  at both ends. LFP's OCV has staging steps of several mV between 10 % points.
- A low-rate OCV test at a grid temperature replaces both inside its SOC range
  (`ocv.sweep_ocv`: the mean of its discharge and charge voltage).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..protocols.hppc_log import HppcLog
from .log_fit import LogFits, check_finite
from .ocv import RcLookup, fill_points, ocv_table, pseudo_ocv, rested_table, sweep_ocv
from .rc_tables import GridAxes
from .segments import IdentificationError

Points = dict[float, list[tuple[float, float]]]  # grid temperature -> [(SOC, OCV)]
NEAR_LEVEL_SOC = 0.003  # a fill point this close to a rested level adds no axis node


@dataclass(frozen=True)
class RestedOcv:
    """OCV at the SOC nodes and grid temperatures, from the rested points alone."""

    nodes_v: NDArray[np.float64]  # (SOC node, grid temperature)
    docv_dt_v_per_k: NDArray[np.float64]  # per SOC node
    points: Points


@dataclass(frozen=True)
class OcvCurve:
    """The identified OCV table and what set it."""

    soc: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    ocv_v: NDArray[np.float64]
    docv_dt_v_per_k: NDArray[np.float64]
    docv_note: str
    fill: Points  # points from the SOC steps (empty where an OCV test replaced them)
    sweeps: dict[float, dict[str, Any]]  # OCV tests by grid temperature


def rested_ocv(per_log: Sequence[LogFits], axes: GridAxes) -> RestedOcv:
    """Rested OCV per SOC node at the grid temperatures (module docstring)."""
    pts = [
        (int(np.argmin(np.abs(axes.soc - f.soc0))), f.temp_c, f.ocv0_v)
        for pl in per_log
        for f in pl.fits
    ]
    nodes, d0 = rested_table(pts, len(axes.soc), axes.temp_c)
    points = {
        float(t): [(float(axes.soc[a]), float(nodes[a, b])) for a in range(len(axes.soc))]
        for b, t in enumerate(axes.temp_c)
    }
    return RestedOcv(nodes, d0, points)


def ocv_curve(
    per_log: Sequence[LogFits],
    axes: GridAxes,
    rested: RestedOcv,
    rc: RcLookup,
    ocv_tests: Sequence[HppcLog] = (),
) -> OcvCurve:
    """OCV from the rested points, the SOC-step fill (through the provisional TECM's
    `rc`) and the OCV tests; dOCV/dT from the rested points unless every temperature has
    an OCV test."""
    fill = _soc_step_fill(per_log, axes, rc)
    fill_socs = {round(s, 4) for pts in fill.values() for s, _ in pts}
    sweeps = ocv_test_sweeps(ocv_tests, axes.temp_c, rested.points)
    for t, sw in sweeps.items():
        fill[t] = []
        fill_socs |= {round(float(s), 4) for s in sw["soc"]}
    near_level = lambda s: np.min(np.abs(axes.soc - s)) < NEAR_LEVEL_SOC  # noqa: E731
    axis = np.array(sorted(set(axes.soc.tolist()) | {s for s in fill_socs if not near_level(s)}))
    points = {t: rested.points[t] + fill[t] for t in rested.points}
    for t, sw in sweeps.items():  # the sweep replaces the rested points inside its range
        inside = lambda s, sw=sw: sw["soc"][0] - 1e-6 <= s <= sw["soc"][-1] + 1e-6  # noqa: E731
        points[t] = [p for p in rested.points[t] if not inside(p[0])] + list(
            zip(sw["soc"].tolist(), sw["ocv_v"].tolist(), strict=True)
        )
    temps, ocv_v, docv_table = ocv_table(points, axis)
    # dOCV/dT from the rested points unless every temperature has an OCV test: the
    # SOC-step fill carries an overpotential error that grows as the cell gets colder,
    # which would leak into the slope across T; the sweeps' mean cancels it
    n_temps = len(axes.temp_c)
    if sweeps and len(sweeps) == n_temps > 1:
        docv, note = docv_table, "slope of the OCV tests' OCV across temperatures"
    else:
        docv = np.interp(axis, axes.soc, rested.docv_dt_v_per_k)
        note = (
            "slope of the rested OCV across temperatures"
            if n_temps > 1
            else "one temperature only: dOCV/dT set to 0 (not identifiable)"
        )
    return OcvCurve(axis, temps, ocv_v, docv, note, fill, sweeps)


def _soc_step_fill(per_log: Sequence[LogFits], axes: GridAxes, rc: RcLookup) -> Points:
    """Pseudo-OCV points every 1 % SOC inside each SOC step between two fitted levels."""
    fill: Points = {float(t): [] for t in axes.temp_c}
    for pl in per_log:
        by_end = {f.end_index + 1: f for f in pl.fits}
        by_start = {lv.start: f for lv, f in zip(pl.levels, pl.fits, strict=True)}
        lg = pl.log
        for load in pl.loads:
            upper, lower = by_end.get(load.start), by_start.get(load.stop)
            if upper is None or lower is None:
                continue
            s, ocv = pseudo_ocv(
                lg.time_s, lg.current_a, lg.voltage_v, lg.soc_pct / 100.0, lg.temp_c,
                load, upper, lower.ocv0_v, rc,
            )  # fmt: skip
            fill[pl.temp_c] += fill_points(s, ocv)
    return fill


def ocv_test_sweeps(
    tests: Sequence[HppcLog], temps: NDArray[np.float64], rested: Points
) -> dict[float, dict[str, Any]]:
    """Pseudo-OCV of each OCV test by grid temperature, compared with the rested points."""
    out: dict[float, dict[str, Any]] = {}
    for log in tests:
        check_finite(log)
        try:
            soc, ocv, gap = sweep_ocv(log.time_s, log.current_a, log.voltage_v, log.soc_pct / 100)
        except ValueError as exc:
            raise IdentificationError(f"{log.name}: OCV test: {exc}") from None
        temp = round(float(np.median(log.ambient_c)), 1)
        match = np.nonzero(np.abs(temps - temp) < 0.5)[0]
        if not match.size:
            raise IdentificationError(
                f"{log.name}: column ambient_c: OCV test at {temp:g} degC, but the HPPC logs "
                f"are at {', '.join(f'{t:g}' for t in temps)} degC"
            )
        t = float(temps[match[0]])
        if t in out:
            raise IdentificationError(f"{log.name}: a second OCV test at {t:g} degC")
        pts = [(s, v) for s, v in rested[t] if soc[0] - 1e-6 <= s <= soc[-1] + 1e-6]
        diff = np.array([np.interp(s, soc, ocv) - v for s, v in pts])
        out[t] = {
            "file": log.name,
            "soc": soc,
            "ocv_v": ocv,
            "half_gap_v": gap,
            "soc_range": [float(soc[0]), float(soc[-1])],
            "mean_temp_c": float(np.mean(log.temp_c)),
            "max_half_gap_v": float(np.max(np.abs(gap))),
            "vs_rested_mean_v": float(np.mean(diff)) if diff.size else float("nan"),
            "vs_rested_max_abs_v": float(np.max(np.abs(diff))) if diff.size else float("nan"),
            "vs_rested_points": len(pts),
        }
    return out
