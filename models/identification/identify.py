"""Identify TECM cell parameters from HPPC logs (paper section 2.1, eq. 1-4 and Figs. 4-7).

Pipeline: each log is segmented into levels of pulses and rests (`identify_pulses`); every
level is fitted, giving R0 (instantaneous step), R1/C1 (fast branch) and C2 with R2 = tau2/C2
(slow branch) per pulse, and the rested OCV; pulses are grouped by |current| into the
current axis and mapped onto the SOC x temperature grid through the TECM's own bilinear
interpolation (`identify_grid`); the current dependence is kept as a table or fitted with
the Butler-Volmer shape per SOC x T; OCV(SOC, T) comes from the rested points, filled
between them from the SOC-step discharges (`identify_ocv`), and dOCV/dT from OCV across
the temperatures. Failed pulses are left out and their nodes filled by interpolation;
everything that happened goes into the report.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cell.params import RC_NAMES, CellParameters
from .arrhenius_nodes import with_arrhenius_nodes
from .grid import fit_butler_volmer, fit_grid
from .level_fit import (
    FitSettings,
    IdentificationError,
    LevelFit,
    PulseFit,
    find_levels,
    fit_level_robust,
    history_profile,
    relaxation_is_informative,
    segment_runs,
)
from .ocv import fill_points, ocv_table, pseudo_ocv, rested_table, sweep_ocv

__all__ = ["HppcLog", "Identification", "IdentificationError", "identify_cell"]

CURRENT_CLUSTER = 0.05  # pulse currents within 5 % form one current-axis value
SOC_CLUSTER = 0.01  # rested SOCs within 1 % SOC are one grid level


@dataclass(frozen=True)
class HppcLog:
    """One HPPC log (columns of the HPPC CSV); `name` is used in messages and the report."""

    name: str
    time_s: NDArray[np.float64]
    current_a: NDArray[np.float64]
    voltage_v: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    ambient_c: NDArray[np.float64]
    soc_pct: NDArray[np.float64]

    @classmethod
    def from_table(cls, name: str, table: Mapping[str, NDArray[np.float64]]) -> HppcLog:
        return cls(name, *(np.asarray(table[c], dtype=float) for c in _COLUMNS))


_COLUMNS = ("time_s", "current_a", "voltage_v", "temp_c", "ambient_c", "soc_pct")


@dataclass
class Identification:
    """The identified parameter set and the report of how it was obtained."""

    cell: CellParameters
    report: dict[str, Any]


@dataclass
class _LogFits:
    log: HppcLog
    temp_c: float  # grid temperature (the log's ambient)
    levels: list[Any]
    fits: list[LevelFit]
    loads: list[Any]
    skipped: list[str]


def _fit_log(log: HppcLog, settings: FitSettings) -> _LogFits:
    for col in _COLUMNS:
        a = getattr(log, col)
        bad = np.nonzero(~np.isfinite(a))[0]
        if bad.size:
            raise IdentificationError(f"{log.name}: row {bad[0] + 2}, column {col}: not finite")
    try:
        runs = segment_runs(log.time_s, log.current_a, settings.pulse_max_s)
    except IdentificationError as exc:
        raise IdentificationError(f"{log.name}: {exc}") from None
    if not any(r.kind == "rest" for r in runs):
        raise IdentificationError(
            f"{log.name}: column current_a: no rests (|current| never falls to zero)"
        )
    levels, skipped = find_levels(runs)
    if not levels:
        raise IdentificationError(
            f"{log.name}: column current_a: no pulses (no current step of at most "
            f"{settings.pulse_max_s:g} s followed by a rest)"
        )
    soc = log.soc_pct / 100.0
    args = (log.time_s, log.current_a, log.voltage_v, soc, log.temp_c)
    informative = [relaxation_is_informative(log.voltage_v, lv) for lv in levels]
    if not any(informative):
        raise IdentificationError(
            f"{log.name}: column voltage_v: no rest before a pulse group shows a relaxation "
            "(tau2 cannot be identified)"
        )
    fits: dict[int, LevelFit] = {}
    why_held: dict[int, str] = {}
    # 1. levels with a relaxation, the slow branch's history at their own R2 and tau2;
    # a relaxation whose slow branch fits none of the pulses after it does not describe
    # them (the end of charge of a physics LFP cell: its overvoltage at full charge
    # is many times the discharge one), so that level is held like a flat rest (3.)
    for k, lv in enumerate(levels):
        if informative[k]:
            fit = fit_level_robust(*args, lv, settings)
            if all(p.problems for p in fit.pulses):
                why_held[k] = "the relaxation before the pulses fits none of them"
            else:
                fits[k] = fit
        else:
            why_held[k] = "flat rest before the pulses"
    if not fits:
        raise IdentificationError(
            f"{log.name}: column voltage_v: no relaxation before a pulse group describes "
            "its pulses (tau2 cannot be identified)"
        )
    # 2. again, with the history following the level above (history_profile)
    for k, lv in enumerate(levels):
        before = fits.get(k - 1)
        profile = history_profile(soc, lv, before) if k in fits and before else None
        if profile is not None:
            fits[k] = fit_level_robust(*args, lv, settings, slow_profile=profile)
    # 3. levels with a flat rest (the first one, in a log that opens with the rested full
    # cell rather than the end of its charge) hold the slow branch of the nearest level
    # with a relaxation
    fitted = sorted(fits)
    for k, lv in enumerate(levels):
        if k in why_held:
            nf = fits[min(fitted, key=lambda j: abs(j - k))]
            fits[k] = fit_level_robust(
                *args, lv, settings, tau2_fixed_s=nf.tau2_rest_s, tau_split_s=nf.tau_split_s,
                c2_fixed_f=nf.tau2_rest_s / nf.r2_rest_ohm, tie_history=False,
            )  # fmt: skip
            fits[k].problems.append(
                f"{why_held[k]}: tau2 and R2 taken from the level at SOC {nf.soc0:.3f}"
            )
    ambient = round(float(np.median(log.ambient_c)), 1)
    loads = [r for r in runs if r.kind == "load"]
    return _LogFits(log, ambient, levels, [fits[k] for k in range(len(levels))], loads, skipped)


def _cluster(values: Sequence[float], tol: float, relative: bool) -> NDArray[np.float64]:
    """Sorted cluster centres of `values` (gaps larger than tol, or tol * value, split)."""
    xs = np.sort(np.asarray(values, dtype=float))
    groups = [[xs[0]]]
    for x in xs[1:]:
        ref = groups[-1][-1]
        if x - ref > (tol * abs(ref) if relative else tol):
            groups.append([x])
        else:
            groups[-1].append(x)
    return np.array([float(np.mean(g)) for g in groups])


def _capacity_ah(logs: Sequence[HppcLog], fallback: float) -> tuple[float, str]:
    caps = []
    for log in logs:
        if np.ptp(log.soc_pct) < 1.0:
            continue
        dt = np.diff(log.time_s)
        ah = np.concatenate([[0.0], np.cumsum(0.5 * (log.current_a[1:] + log.current_a[:-1]) * dt)])
        slope = np.polyfit(ah / 3600.0, log.soc_pct, 1)[0]
        caps.append(-100.0 / slope)
    if not caps:
        return fallback, "soc_pct does not change: capacity taken from the base cell"
    return float(np.mean(caps)), "coulomb count of current_a against soc_pct"


def identify_cell(
    logs: Sequence[HppcLog],
    base: CellParameters,
    current_dependence: str = "butler_volmer",
    settings: FitSettings | None = None,
    name: str = "identified",
    metadata: Mapping[str, Any] | None = None,
    ocv_tests: Sequence[HppcLog] = (),
) -> Identification:
    """Identify a cell from HPPC logs; `base` supplies what HPPC cannot (mass, heat
    capacity, voltage limits, nominal voltage). `ocv_tests` (low-rate discharge then
    charge, models/ocv_protocol.py) give OCV(SOC) at their temperatures instead of the
    SOC-step fill; each must be at one of the HPPC logs' ambient temperatures."""
    if current_dependence not in ("butler_volmer", "table"):
        raise ValueError("current_dependence must be 'butler_volmer' or 'table'")
    settings = settings or FitSettings()
    per_log = [_fit_log(log, settings) for log in logs]
    temps = np.array(sorted({pl.temp_c for pl in per_log}))
    pulses: list[tuple[_LogFits, PulseFit]] = [
        (pl, p) for pl in per_log for f in pl.fits for p in f.pulses
    ]
    currents = _cluster([abs(p.current_a) for _, p in pulses], CURRENT_CLUSTER, True)
    soc_axis = np.round(
        _cluster([f.soc0 for pl in per_log for f in pl.fits], SOC_CLUSTER, False), 6
    )
    cls_of = lambda p: int(np.argmin(np.abs(currents - abs(p.current_a))))  # noqa: E731

    # --- RC tables on (SOC, T, |I|)
    tables = {k: np.empty((len(soc_axis), len(temps), len(currents))) for k in RC_NAMES}
    filled_nodes: list[dict[str, Any]] = []
    for c in range(len(currents)):
        ok = [p for _, p in pulses if p.ok and cls_of(p) == c]
        if not ok:
            raise IdentificationError(f"no usable pulse at {currents[c]:.3g} A")
        for key in RC_NAMES:
            # where the slow branch vanished (R2 ~ 0), its C2 (~ the bound) is meaningless:
            # that node's C2 comes from its neighbours, or R2 x C2 interpolated between it
            # and them would give a slow branch of hours
            use = [p for p in ok if not (key == "c2_f" and p.slow_branch_vanished)]
            s_obs = np.array([p.soc_r0 if key == "r0_ohm" else p.soc for p in use])
            t_obs = np.array([p.temp_r0_c if key == "r0_ohm" else p.temp_c for p in use])
            vals = np.array([getattr(p, key) for p in use])
            try:
                grid, filled = fit_grid(soc_axis, temps, s_obs, t_obs, vals)
            except ValueError as exc:
                raise IdentificationError(f"{currents[c]:.3g} A, {key}: {exc}") from None
            tables[key][:, :, c] = grid
            for a, b in zip(*np.nonzero(filled), strict=True):
                filled_nodes.append(
                    {"parameter": key, "soc": float(soc_axis[a]), "temp_c": float(temps[b]),
                     "current_a": float(currents[c])}
                )  # fmt: skip
    if any(np.any(v <= 0) for v in tables.values()):
        bad = next(k for k, v in tables.items() if np.any(v <= 0))
        raise IdentificationError(f"identified {bad} is not positive everywhere")

    # --- Butler-Volmer current dependence per SOC x T
    bv: dict[str, NDArray[np.float64]] = {}
    bv_residual: dict[str, float] = {}
    if current_dependence == "butler_volmer":
        for r in ("r0", "r1", "r2"):
            inf_, ct, iref = (np.empty((len(soc_axis), len(temps))) for _ in range(3))
            worst = 0.0
            for a in range(len(soc_axis)):
                for b in range(len(temps)):
                    (inf_[a, b], ct[a, b], iref[a, b]), res = fit_butler_volmer(
                        currents, tables[f"{r}_ohm"][a, b, :]
                    )
                    worst = max(worst, res)
            bv[f"{r}_inf_ohm"], bv[f"{r}_ct_ohm"], bv[f"{r}_iref_a"] = inf_, ct, iref
            bv_residual[f"{r}_ohm"] = worst
        for cap in ("c1_f", "c2_f"):
            bv[cap] = tables[cap].mean(axis=2)

    capacity, capacity_note = _capacity_ah(logs, base.capacity_ah)
    # rested OCV at the grid temperatures: the cell rests at its own temperature (an
    # insulated test warms it by ~10 K), so OCV is regressed on that temperature per level
    rested_pts = [
        (int(np.argmin(np.abs(soc_axis - f.soc0))), f.temp_c, f.ocv0_v)
        for pl in per_log
        for f in pl.fits
    ]
    ocv_nodes, d0 = rested_table(rested_pts, len(soc_axis), temps)
    rested_ocv = {
        float(t): [(float(soc_axis[a]), float(ocv_nodes[a, b])) for a in range(len(soc_axis))]
        for b, t in enumerate(temps)
    }

    def make_cell(ocv_axis, ocv_temps, ocv_v, docv, meta) -> CellParameters:
        return CellParameters(
            name=name, capacity_ah=capacity, nominal_voltage_v=base.nominal_voltage_v,
            voltage_min_v=base.voltage_min_v, voltage_max_v=base.voltage_max_v,
            mass_kg=base.mass_kg, specific_heat_j_per_kgk=base.specific_heat_j_per_kgk,
            soc_axis=soc_axis, temp_axis_c=temps, current_axis_a=currents,
            current_dependence=current_dependence,
            tables={k: np.round(v, 9) for k, v in tables.items()},
            butler_volmer={k: np.round(v, 9) for k, v in bv.items()},
            ocv_soc_axis=ocv_axis, ocv_temp_axis_c=ocv_temps, ocv_v=ocv_v,
            docv_dt_v_per_k=docv, metadata=dict(meta),
        )  # fmt: skip

    # --- OCV: rested points, filled between them from the SOC-step discharges
    provisional = make_cell(soc_axis, temps, ocv_nodes, d0, {})
    rc = lambda s, t, i: provisional.rc_at_many(s, t, i)[0]  # noqa: E731
    fill: dict[float, list[tuple[float, float]]] = {float(t): [] for t in temps}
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
    fill_socs = {round(s, 4) for pts in fill.values() for s, _ in pts}
    near_level = lambda s: np.min(np.abs(soc_axis - s)) < 0.003  # noqa: E731
    ocv_axis = np.array(
        sorted(set(soc_axis.tolist()) | {s for s in fill_socs if not near_level(s)})
    )
    sweeps = _ocv_tests(ocv_tests, temps, rested_ocv)
    for t, sw in sweeps.items():
        fill[t] = []
        fill_socs |= {round(float(s), 4) for s in sw["soc"]}
    ocv_axis = np.array(
        sorted(set(soc_axis.tolist()) | {s for s in fill_socs if not near_level(s)})
    )
    ocv_points = {t: rested_ocv[t] + fill[t] for t in rested_ocv}
    for t, sw in sweeps.items():  # the sweep replaces the rested points inside its range
        inside = lambda s, sw=sw: sw["soc"][0] - 1e-6 <= s <= sw["soc"][-1] + 1e-6  # noqa: E731
        ocv_points[t] = [p for p in rested_ocv[t] if not inside(p[0])] + list(
            zip(sw["soc"].tolist(), sw["ocv_v"].tolist(), strict=True)
        )
    ocv_temps, ocv_v, docv_table = ocv_table(ocv_points, ocv_axis)
    # dOCV/dT from the rested points unless every temperature has an OCV test: the
    # SOC-step fill carries an overpotential error that grows as the cell gets colder,
    # which would leak into the slope across T; the sweeps' mean cancels it
    if sweeps and len(sweeps) == len(temps) > 1:
        docv, docv_note = docv_table, "slope of the OCV tests' OCV across temperatures"
    else:
        docv = np.interp(ocv_axis, soc_axis, d0)
        docv_note = (
            "slope of the rested OCV across temperatures"
            if len(temps) > 1
            else "one temperature only: dOCV/dT set to 0 (not identifiable)"
        )

    report = _report(
        per_log, pulses, cls_of, currents, soc_axis, temps, filled_nodes, bv_residual,
        rested_ocv, fill, capacity, capacity_note, current_dependence,
    )  # fmt: skip
    report["ocv"]["docv_dt"] = docv_note
    report["ocv"]["ocv_tests"] = {
        str(t): {k: v for k, v in sw.items() if k not in ("soc", "ocv_v", "half_gap_v")}
        | {"points": list(zip(sw["soc"].tolist(), sw["ocv_v"].tolist(), strict=True))}
        for t, sw in sweeps.items()
    }
    meta = dict(metadata or {})
    meta.setdefault("identification", report["summary"])
    cell = make_cell(ocv_axis, ocv_temps, np.round(ocv_v, 6), np.round(docv, 9), meta)
    cell = with_arrhenius_nodes(cell)
    report["grid"]["temp_c_written"] = cell.temp_axis_c.tolist()
    report["grid"]["temp_nodes"] = (
        "tested temperatures, and between them nodes on the Arrhenius curve (ln R linear in "
        "1/T) through each pair of neighbours, so the TECM's linear interpolation follows it"
    )
    return Identification(cell, report)


def _ocv_tests(
    tests: Sequence[HppcLog], temps: NDArray[np.float64], rested: dict[float, list]
) -> dict[float, dict[str, Any]]:
    """Pseudo-OCV of each OCV test by grid temperature, compared with the rested points."""
    out: dict[float, dict[str, Any]] = {}
    for log in tests:
        for col in _COLUMNS:
            bad = np.nonzero(~np.isfinite(getattr(log, col)))[0]
            if bad.size:
                raise IdentificationError(f"{log.name}: row {bad[0] + 2}, column {col}: not finite")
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


def _report(
    per_log, pulses, cls_of, currents, soc_axis, temps, filled_nodes, bv_residual,
    rested_ocv, fill, capacity, capacity_note, current_dependence,
) -> dict[str, Any]:  # fmt: skip
    pulse_rows = []
    for pl, p in pulses:
        row = dataclasses.asdict(p)
        row.pop("index")
        row.update(
            file=pl.log.name, data_row=p.index + 2, current_class_a=float(currents[cls_of(p)])
        )
        row["status"] = "ok" if p.ok else "failed (filled by interpolation)"
        pulse_rows.append(row)
    levels = [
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
    ok = [p for _, p in pulses if p.ok]
    summary = {
        "files": [pl.log.name for pl in per_log],
        "temperatures_c": temps.tolist(),
        "pulses": len(pulses),
        "pulses_failed": len(pulses) - len(ok),
        "min_r_squared": min((p.r_squared for p in ok), default=float("nan")),
        "max_rmse_v": max((p.rmse_v for p in ok), default=float("nan")),
        "nodes_filled": len(filled_nodes),
        "capacity_ah": capacity,
    }
    return {
        "schema": "packtherm.identify-report/1",
        "summary": summary,
        "capacity_ah": capacity,
        "capacity_source": capacity_note,
        "current_dependence": current_dependence,
        "grid": {
            "soc": soc_axis.tolist(),
            "temp_c": temps.tolist(),
            "current_a": currents.tolist(),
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
        "levels": levels,
        "pulses": pulse_rows,
        "filled_nodes": filled_nodes,
        "butler_volmer_max_rel_residual": bv_residual,
        "ocv": {
            "rested": {str(t): sorted(v) for t, v in rested_ocv.items()},
            "rested_temperature_note": "rested OCV regressed on the cell temperature at rest "
            "and evaluated at the grid temperatures",
            "filled_from_soc_steps": {str(t): sorted(v) for t, v in fill.items()},
        },
    }
