"""OCV(SOC, T) and dOCV/dT of an identification: which points set the curve, and how.

- Rested points: each level's rested OCV (its relaxation's asymptote), regressed on the
  cell's temperature at rest per SOC node (an insulated test warms the cell by ~10 K)
  and evaluated at the grid temperatures; their slope across temperature is dOCV/dT.
- Between them, one of `OCV_METHODS` (`method`):
  * `soc-steps` (the default): the SOC-step pseudo-OCV between two fitted levels
    (`ocv.pseudo_ocv`: the measured voltage of the SOC step plus the overpotential the
    provisional TECM predicts, tied to the rested points at both ends, the upper end's
    mismatch decaying within the step's first minutes);
  * `hybrid`: a shape-preserving (PCHIP, monotone) interpolation of the rested points,
    except in the SOC intervals where the SOC-step pseudo-OCV departs from it by more
    than `HYBRID_DEPARTURE_V`: there the rested points cannot describe the curve (LFP's
    steep rise into full charge, graphite's staging step near empty, or steps so coarse
    that a staging step falls between two points) and the SOC step sets it;
  * `pchip`: the shape-preserving interpolation everywhere;
  * `linear`: the chord between rested points.
  Measured on the physics cell over seven HPPC protocols (`bench/bench_accuracy.py`,
  README), with the SOC step placed at the particles' surface SOC (`ocv.pseudo_ocv`):
  the SOC step gives the lowest mean drive error over the six tuned protocols (0.70 mV
  MAE against 0.95 for `hybrid`) and the lowest worst case on the held-out one (0.95
  against 1.58 mV), so it is the default; the interpolation is nearer the physics only
  at low current just below a steep end of charge (held-out, SOC 0.84-0.92). The
  chord misses graphite's staging steps (up to 24 mV on the drives), and the
  interpolation alone the end of charge.
- A low-rate OCV test at a grid temperature replaces both inside its SOC range
  (`ocv.sweep_ocv`: the mean of its discharge and charge voltage).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from ..protocols.hppc_log import HppcLog
from .log_fit import LogFits, check_finite
from .ocv import (
    SOC_LAG_25C_S,
    RcLookup,
    fill_points,
    inner_grid,
    ocv_table,
    pseudo_ocv,
    rested_table,
    sweep_ocv,
)
from .rc_tables import GridAxes
from .segments import IdentificationError

Points = dict[float, list[tuple[float, float]]]  # grid temperature -> [(SOC, OCV)]
NEAR_LEVEL_SOC = 0.003  # a fill point this close to a rested level adds no axis node
OCV_METHODS = ("hybrid", "pchip", "linear", "soc-steps")
SOC_STEP_METHODS = ("hybrid", "soc-steps")  # the methods that run the SOC-step fill
DEFAULT_OCV_METHOD = "soc-steps"
HYBRID_DEPARTURE_V = 5e-3  # a SOC step departing further from the interpolation sets it
CURVE_STEP_SOC = 0.01  # an interpolated curve is written every 1 % SOC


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
    method: str = DEFAULT_OCV_METHOD
    intervals: dict[float, list[dict[str, Any]]] | None = None  # what set each interval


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
    method: str = DEFAULT_OCV_METHOD,
    soc_lag_25c_s: float = SOC_LAG_25C_S,
) -> OcvCurve:
    """OCV from the rested points, between them by `method` (module docstring; the
    SOC-step fill runs through the provisional TECM's `rc` and places each value at the
    surface SOC, `soc_lag_25c_s` its lag at 25 C), and the OCV tests; dOCV/dT from the
    rested points unless every temperature has an OCV test."""
    if method not in OCV_METHODS:
        raise ValueError(f"OCV method must be one of {', '.join(OCV_METHODS)}, got {method!r}")
    steps = _soc_step_fill(per_log, axes, rc, soc_lag_25c_s) if method in SOC_STEP_METHODS else None
    between, intervals = _between_rested(axes, rested, steps, method)
    fill = {t: list(pts) for t, pts in between.items()}
    fill_socs = {round(s, 4) for pts in fill.values() for s, _ in pts}
    sweeps = ocv_test_sweeps(ocv_tests, axes.temp_c, rested.points)
    for t, sw in sweeps.items():
        fill[t] = []
        fill_socs |= {round(float(s), 4) for s in sw["soc"]}
        for row in intervals[t]:
            if row["soc"][0] >= sw["soc"][0] - 1e-6 and row["soc"][1] <= sw["soc"][-1] + 1e-6:
                row["set_by"] = "OCV test"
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
    set_by_steps = {t: [] for t in fill} if steps is None else {
        t: [p for p in fill[t] if any(r["set_by"] == "SOC step" and r["soc"][0] < p[0] < r["soc"][1]
                                      for r in intervals[t])]
        for t in fill
    }  # fmt: skip
    return OcvCurve(axis, temps, ocv_v, docv, note, set_by_steps, sweeps, method, intervals)


def _between_rested(
    axes: GridAxes, rested: RestedOcv, steps: Points | None, method: str
) -> tuple[Points, dict[float, list[dict[str, Any]]]]:
    """Points between the rested ones per grid temperature, and per SOC interval between
    two rested levels what set it (and how far the SOC step departs from the
    shape-preserving interpolation there)."""
    soc = axes.soc
    out: Points = {}
    intervals: dict[float, list[dict[str, Any]]] = {}
    for b, temp in enumerate(axes.temp_c):
        t = float(temp)
        nodes = rested.nodes_v[:, b]
        curve = PchipInterpolator(soc, nodes) if len(soc) > 1 else None
        stepped = sorted(steps[t]) if steps is not None else []
        out[t], intervals[t] = [], []
        for a in range(len(soc) - 1):
            lo, hi = float(soc[a]), float(soc[a + 1])
            pts = [(s, v) for s, v in stepped if lo < s < hi]
            grid = inner_grid(lo, hi, CURVE_STEP_SOC)
            interp = [(float(s), float(curve(s))) for s in grid] if curve is not None else []
            departure = (
                max(abs(v - float(curve(s))) for s, v in pts) if pts and curve is not None else None
            )
            if method == "soc-steps" or (
                method == "hybrid" and departure is not None and departure > HYBRID_DEPARTURE_V
            ):
                chosen, what = (pts, "SOC step") if pts else ([], "chord of the rested points")
            elif method in ("pchip", "hybrid"):
                chosen, what = interp, "shape-preserving interpolation of the rested points"
            else:
                chosen, what = [], "chord of the rested points"
            out[t] += chosen
            intervals[t].append(
                {"soc": [lo, hi], "set_by": what, "soc_step_departure_v": departure}
            )
    return out, intervals


def _soc_step_fill(
    per_log: Sequence[LogFits], axes: GridAxes, rc: RcLookup, soc_lag_25c_s: float
) -> Points:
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
                load, upper, lower.ocv0_v, rc, soc_lag_25c_s,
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
