"""Kalman-corrected TECM against physics truth on the reference drives.

    python bench/bench_estimator.py [--drives DIR] [--split test] [--out FILE] [--offcentre]
                                    [--sensor-step K]

Reads the drive list from DIR/manifest.json (`tools/reference_drives.py`: per drive its
split, pack, cooling_w_per_k, driver, ambient_c and csv; default out/reference-drives) and
runs, on every drive of the chosen split(s), the estimator and the open-loop TECM
(`packtherm.models.estimation.replay.replay_drive`, what `packtherm estimate` runs):

- nominal: the bundled cell, a 1 degC sensor;
- mis-set: r=1.3, capacity=0.9 (and cooling=0.5 on cooled drives) given to both;
- realistic sensor: 0.1 K noise before the 1 degC quantisation, +0.3 K offset (learned,
  prior 0.5 K), 20 s lag, a 60 s dropout at 40 % of the drive; nominal and mis-set cell;
- SOC from a start 10 % too high, with the BMS SOC as a measurement and from voltage alone;
- a noisy 1 degC sensor (0.02 K white noise before the quantisation, what the default
  config's `sensor_noise_k` says), whose readings flicker at an edge: nominal and mis-set
  cell, and nominal with the edge update kept throughout (what auto did before it watched
  for flicker);
- on cooled drives, what the mis-set run's 1 degC readings can say about hA at all: the hA
  factors whose TECM explains every reading, and the RMSE no estimator can beat for all of
  them (`packtherm.models.estimation.consistency`).

The BMS SOC is the truth with a Gauss-Markov error (0.5 %, 600 s) at 0.5 % resolution.
Cost: the median per-tick cost of predict + update over every nominal tick, beside one
`Tecm.step` of the same cell timed in the same run. `--offcentre` adds drives that start
soaked at 25.3 and 24.6 degC (built with `packtherm simulate` and `packtherm reference
drive` into --work, cached), whose start is not a band centre of the 1 degC sensor.
`--sensor-step 0.25` runs every case but the realistic sensor with a 0.25 degC sensor.
Writes bench/results/estimator.json and prints the tables with the targets.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import read_drive_log
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.estimation import EstimatorConfig
from packtherm.models.estimation.consistency import cooling_consistency
from packtherm.models.estimation.perturb import perturb_cell
from packtherm.models.estimation.replay import BmsSpec, Perturbation, SensorSpec, replay_drive

ROOT = Path(__file__).resolve().parents[1]
CELL = bundled(DEFAULT_CELL)
BMS = BmsSpec(error_sigma_pct=0.5, error_tau_s=600.0, resolution_pct=0.5)
REAL_NOISE_K, REAL_OFFSET_K, REAL_LAG_S, REAL_DROPOUT_S, LEARN_OFFSET_K = 0.1, 0.3, 20.0, 60.0, 0.5
SOC_START_ERROR_PCT = 10.0
NOISY_NOISE_K = 0.02
MISSET_R, MISSET_CAPACITY, MISSET_COOLING = 1.3, 0.9, 0.5
SENSOR_LIMIT_MARGIN_K = 0.05  # the TECM's own error allowed outside a band (<= 0.04 K seen)
OFFCENTRE = (
    # name, cycle, driver, ambient, vehicle, pack, cooling, seed
    ("offc-bus-5p-aggr-25.3c-cool", "bus-route", "aggressive", 25.3, "city-bus-160s5p.yaml",
     "160S5P", 1.0, 41),
    ("offc-bus-5p-gentle-24.6c-ins", "bus-route", "gentle", 24.6, "city-bus-160s5p.yaml",
     "160S5P", 0.0, 42),
)  # fmt: skip
TARGETS = {
    "nominal_rmse_k": 0.05,
    "nominal_max_k": 0.15,
    "misset_rmse_k": 0.1,
    "misset_open_loop_ratio": 3.0,  # open-loop RMSE / estimate RMSE, high-load drives
    "r_ratio_tolerance": 0.02,  # |(r_misset / r_nominal) * 1.3 - 1| after 600 s
    "soc_bms_1pct_s": 60.0,
    "cost_median_us": 200.0,
}
HIGH_LOAD_PACK = "160S5P"  # the high-load pack (cells to ~4.7C)


def _shown(path: Path) -> str:
    """A path as the results JSON records it: relative to the repository if inside it."""
    full = path.absolute()  # not resolved: out/reference-drives may be a link elsewhere
    return str(full.relative_to(ROOT)) if full.is_relative_to(ROOT) else str(path)


def load_records(drives_dir: Path, splits: list[str]) -> list[dict[str, Any]]:
    manifest = drives_dir / "manifest.json"
    if not manifest.is_file():
        raise SystemExit(f"{manifest}: no manifest (build it with tools/reference_drives.py)")
    data = json.loads(manifest.read_text())
    recs = [d for d in data["drives"] if d["split"] in splits]
    missing = [
        d["name"] for d in recs if not (drives_dir / d.get("csv", d["name"] + ".csv")).is_file()
    ]
    if missing:
        raise SystemExit(f"{drives_dir}: drives listed but absent: {', '.join(missing)}")
    return recs


def build_offcentre(work: Path) -> list[dict[str, Any]]:
    """The off-centre drives (simulated, then through the physics cell); cached in work."""
    from packtherm.service.cli import main as packtherm

    work.mkdir(parents=True, exist_ok=True)
    recs = []
    for name, cycle, driver, ambient, vehicle, pack, cooling, seed in OFFCENTRE:
        ref = work / f"{name}.csv"
        if not ref.exists():
            sim = work / "sim" / name
            for argv in (
                ["simulate", "--cycle", cycle, "--driver", driver, "--ambient", ambient, "--soc",
                 0.85, "--seed", seed, "--vehicle", ROOT / "deploy" / "vehicles" / vehicle,
                 "--cooling", cooling, "--out", sim],
                ["reference", "drive", "--from", sim / "drive.csv", "--pack", pack, "--cooling",
                 cooling, "--out", ref],
            ):  # fmt: skip
                if packtherm([str(a) for a in argv]) != 0:
                    raise SystemExit(f"packtherm {argv[0]} failed for {name}")
        recs.append({"name": name, "split": "offcentre", "pack": pack, "driver": driver,
                     "cooling_w_per_k": cooling, "ambient_c": ambient, "csv": ref.name,
                     "dir": str(work)})  # fmt: skip
    return recs


def cases(rec: dict[str, Any], duration_s: float, step_k: float) -> dict[str, dict[str, Any]]:
    """The runs of one drive: name -> replay_drive arguments and estimator settings; the
    sensor's step is `step_k` (the estimator is told it), the realistic sensor's 1 degC."""
    cooled = rec["cooling_w_per_k"] > 0
    misset = Perturbation(MISSET_R, MISSET_CAPACITY, MISSET_COOLING if cooled else 1.0)
    a = 0.4 * duration_s
    real = SensorSpec(1.0, REAL_NOISE_K, REAL_LAG_S, REAL_OFFSET_K, ((a, a + REAL_DROPOUT_S - 1),))
    plain, noisy = SensorSpec(step_k), SensorSpec(step_k, NOISY_NOISE_K)
    real_cfg = {"sensor_step_k": 1.0, "sensor_noise_k": REAL_NOISE_K, "sensor_lag_s": REAL_LAG_S,
                "sensor_offset_sigma_k": LEARN_OFFSET_K}  # fmt: skip
    return {
        "nominal": {"sensor": plain},
        "misset": {"sensor": plain, "perturb": misset},
        "real_nominal": {"sensor": real, "cfg": real_cfg},
        "real_misset": {"sensor": real, "perturb": misset, "cfg": real_cfg},
        "noisy_nominal": {"sensor": noisy},
        "noisy_misset": {"sensor": noisy, "perturb": misset},
        "noisy_nominal_edge": {"sensor": noisy, "cfg": {"band_update": "edge"}},
        "soc_bms": {"sensor": plain, "soc_start_error_pct": SOC_START_ERROR_PCT},
        "soc_voltage": {
            "sensor": plain,
            "soc_start_error_pct": SOC_START_ERROR_PCT,
            "cfg": {"use_soc_bms": False},
        },
    }


def run_drive(rec, drives_dir: Path, base: EstimatorConfig, cell, seed: int) -> dict[str, Any]:
    log = read_drive_log(Path(rec.get("dir", drives_dir)) / rec.get("csv", rec["name"] + ".csv"))
    pack = PackLayout.parse(rec["pack"])
    t = log["time_s"]
    peak_c = float(np.max(np.abs(log["current_a"]))) / pack.parallel / cell.capacity_ah
    out: dict[str, Any] = {"pack": rec["pack"], "cooling_w_per_k": rec["cooling_w_per_k"],
                           "ambient_c": rec["ambient_c"], "driver": rec["driver"],
                           "duration_s": float(t[-1] - t[0]), "peak_c_rate": peak_c,
                           "high_load": rec["pack"] == HIGH_LOAD_PACK}  # fmt: skip
    tables = {}
    for name, c in cases(rec, float(t[-1] - t[0]), base.sensor_step_k).items():
        cfg = base.replace(**c.get("cfg", {}))
        res = replay_drive(
            log, cell, pack, rec["cooling_w_per_k"], cfg, c.get("sensor", SensorSpec()), BMS,
            c.get("perturb", Perturbation()), c.get("soc_start_error_pct", 0.0), seed,
        )  # fmt: skip
        tables[name] = res.table
        out[name] = res.report
    # learned resistance factor, mis-set over nominal, against 1/1.3 from 10 minutes on
    ratio = tables["misset"]["r_scale_est"] / tables["nominal"]["r_scale_est"]
    late = tables["misset"]["time_s"] - t[0] >= 600.0
    dev = np.abs(ratio[late] * MISSET_R - 1.0)
    out["r_ratio_max_dev"] = float(np.max(dev)) if dev.size else math.nan
    out["r_ratio_end"] = float(ratio[-1])
    out["soc_voltage_path"] = _soc_path(tables["soc_voltage"])
    if rec["cooling_w_per_k"] > 0:
        out["misset_sensor_limit"] = _sensor_limit(
            log, cell, pack, rec, tables["misset"], base.sensor_step_k
        )
    return out


def _sensor_limit(log, cell, pack, rec, tab, step_k: float) -> dict[str, Any]:
    """What the mis-set run's readings can say about hA: the consistent factors and the
    error no estimator can avoid for all of them (`cooling_consistency`), each hypothesis
    given the true resistance and the mis-set capacity and hA."""
    lim = cooling_consistency(
        perturb_cell(cell, 1.0, MISSET_CAPACITY), pack, rec["cooling_w_per_k"] * MISSET_COOLING,
        log["time_s"], log["current_a"], log["ambient_c"], tab["temp_sensor_c"],
        float(log["soc_pct"][0]) / 100.0, float(log["temp_c"][0]), step_k, SENSOR_LIMIT_MARGIN_K,
    )  # fmt: skip
    lo, hi = lim.consistent_range
    return {"consistent_factor_range": [lo, hi], "true_factor": 1.0 / MISSET_COOLING,
            "range_reaches_grid_end": bool(lim.consistent[0] or lim.consistent[-1]),
            "minimax_rmse_k": lim.minimax_rmse_k, "pair": list(lim.pair),
            "margin_k": SENSOR_LIMIT_MARGIN_K}  # fmt: skip


def _soc_path(tab) -> dict[str, float]:
    """Where the voltage-only SOC got to: error at 5/10/20 minutes and the end, SOC range."""
    t = tab["time_s"] - tab["time_s"][0]
    err = tab["soc_est_pct"] - tab["soc_true_pct"]
    out = {
        f"err_{m}min_pct": float(np.interp(60 * m, t, err)) for m in (5, 10, 20) if t[-1] >= 60 * m
    }
    out["err_end_pct"] = float(err[-1])
    out["soc_true_range_pct"] = [
        float(np.min(tab["soc_true_pct"])),
        float(np.max(tab["soc_true_pct"])),
    ]
    return out


SIGMA_CASES = ("nominal", "misset", "real_nominal", "real_misset", "noisy_nominal", "noisy_misset")


def sigma_calibration(drives: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Per case, all drives pooled: the share of ticks whose temperature error is beyond 2
    and 3 of the estimate's own sigma (a Gaussian's: 0.046, 0.0027), and the range of the
    drives' median |error| / sigma (0.67)."""
    out = {}
    for case in SIGMA_CASES:
        rows = [(r[case]["temperature_k"]["estimate_sigma_check"],
                 r[case]["temperature_k"]["estimate"]["samples"]) for r in drives.values()]  # fmt: skip
        n = sum(k for _, k in rows)
        out[case] = {
            "beyond_2_sigma": sum(c["beyond_2_sigma"] * k for c, k in rows) / n,
            "beyond_3_sigma": sum(c["beyond_3_sigma"] * k for c, k in rows) / n,
            "median_abs_z_range": [
                min(c["median_abs_z"] for c, _ in rows),
                max(c["median_abs_z"] for c, _ in rows),
            ],
        }
    return out


def tecm_step_cost_us(cell, repeats: int = 5) -> float:
    """Median cost of one `Tecm.step` (the scalar 1 Hz path), same cell, same run."""
    model = Tecm(cell, PackLayout(160, 5), 1.0)
    rng = np.random.default_rng(0)
    cur = np.clip(np.cumsum(rng.normal(0, 5, 3000)), -80, 80).tolist()
    per = []
    for _ in range(repeats):
        state = model.rest_state(0.7, 25.0)
        step = model.step
        t0 = time.perf_counter()
        for i in cur:
            state = step(state, i, 1.0, 298.15).state
        per.append((time.perf_counter() - t0) / len(cur) * 1e6)
    return statistics.median(per)


def filterpy_loop_cost_us(cell, ticks: int = 400) -> float:
    """The same process model under filterpy's own `UnscentedKalmanFilter`, which calls it once
    per sigma point in a Python loop: the alternative the vectorised filter was chosen over.

    State [SOC, U1, U2, T, ln r, ln c, ln Q], `Tecm.step` per sigma point, the voltage as its
    one measurement; per-tick median of predict + update (a cost baseline, not a filter).
    """
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    model = Tecm(cell, PackLayout(160, 5), 1.0)
    i_now = [0.0, 0.0]

    def fx(x, dt):  # one plain Tecm.step per sigma point (the factors ride along, for cost)
        r = model.step(TecmState(x[0], x[1], x[2], x[3], i_now[0]), i_now[1], dt, 298.15)
        return np.array([r.soc, r.u_rc1_v, r.u_rc2_v, r.temp_k, x[4], x[5], x[6]])

    def hx(x):
        return np.array([cell.ocv_at(x[0], x[3] - 273.15) - i_now[1] * 0.002 - x[1] - x[2]])

    ukf = UnscentedKalmanFilter(7, 1, 1.0, hx, fx, MerweScaledSigmaPoints(7, 1.0, 2.0, 0.0))
    ukf.x = np.array([0.7, 0.0, 0.0, 298.15, 0.0, 0.0, 0.0])
    ukf.P = np.diag([1e-4, 1e-8, 1e-8, 0.01, 0.09, 0.25, 0.0025])
    ukf.Q = np.diag([1e-10, 1e-12, 1e-12, 1e-8, 4e-6, 4e-6, 1e-8])
    ukf.R = np.array([[1.6e-5]])
    rng = np.random.default_rng(0)
    cur = np.clip(np.cumsum(rng.normal(0, 5, ticks)), -80, 80)
    per = []
    for k in range(1, ticks):
        i_now[0], i_now[1] = cur[k - 1], cur[k]
        t0 = time.perf_counter()
        ukf.predict()
        ukf.update(np.array([3.3]))
        per.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(per)


def check(results: dict[str, Any]) -> dict[str, Any]:
    """Which targets hold on which drive."""
    out: dict[str, Any] = {}
    for name, r in results["drives"].items():
        n, m = r["nominal"]["temperature_k"], r["misset"]["temperature_k"]
        rn, rm = r["real_nominal"]["temperature_k"], r["real_misset"]["temperature_k"]
        c = {
            "nominal_rmse": n["estimate"]["rmse"] <= TARGETS["nominal_rmse_k"],
            "nominal_max": n["estimate"]["max"] <= TARGETS["nominal_max_k"],
            "nominal_beats_sensor": n["estimate"]["rmse"] < n["sensor"]["rmse"],
            "nominal_not_worse_than_open_loop": n["estimate"]["rmse"] <= n["open_loop"]["rmse"],
            "misset_rmse": m["estimate"]["rmse"] <= TARGETS["misset_rmse_k"],
            "r_ratio_within_2pct": r["r_ratio_max_dev"] <= TARGETS["r_ratio_tolerance"],
            "real_beats_sensor": rn["estimate"]["rmse"] < rn["sensor"]["rmse"]
            and rm["estimate"]["rmse"] < rm["sensor"]["rmse"],
            "real_misset_beats_open_loop": rm["estimate"]["rmse"] < rm["open_loop"]["rmse"],
            "real_nominal_beats_open_loop": rn["estimate"]["rmse"] < rn["open_loop"]["rmse"],
            "soc_bms_1pct_in_60s": r["soc_bms"]["soc_pct"]["time_to_1pct_s"]
            <= TARGETS["soc_bms_1pct_s"],
        }
        if r["high_load"]:
            ratio = m["open_loop"]["rmse"] / max(m["estimate"]["rmse"], 1e-12)
            c["misset_3x_better_than_open_loop"] = ratio >= TARGETS["misset_open_loop_ratio"]
        out[name] = c
    return out


def print_tables(results: dict[str, Any], checks: dict[str, Any]) -> None:
    def f(x, d=3):
        return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"

    print("\nTemperature RMSE / max [K] (sensor | open loop | estimate); r ratio = learned factor "
          "mis-set/nominal x 1.3 - 1, max after 10 min")  # fmt: skip
    head = (f"{'drive':34s} {'case':13s} {'sensor':>13s} {'open loop':>13s} {'estimate':>13s} "
            f"{'r end':>6s} {'c end':>6s} {'resets':>6s}")  # fmt: skip
    print(head)
    for name, r in results["drives"].items():
        for case in (
            "nominal",
            "misset",
            "real_nominal",
            "real_misset",
            "noisy_nominal",
            "noisy_misset",
            "noisy_nominal_edge",
        ):
            t = r[case]["temperature_k"]
            sens, ol, est = (f"{f(t[k]['rmse'])}/{f(t[k]['max'])}" for k in
                             ("sensor", "open_loop", "estimate"))  # fmt: skip
            print(f"{name:34s} {case:13s} {sens:>13s} {ol:>13s} "
                  f"{est:>13s} {f(r[case]['end']['r_scale']):>6s} "
                  f"{f(r[case]['end']['cooling_scale'], 2):>6s} {r[case]['resets']:>6d}")  # fmt: skip
        print(f"{'':34s} r ratio dev {f(r['r_ratio_max_dev'], 4)}; SOC: BMS within 1 % after "
              f"{f(r['soc_bms']['soc_pct']['time_to_1pct_s'], 0)} s, voltage only "
              f"{f(r['soc_voltage']['soc_pct']['time_to_1pct_s'], 0)} s (end error "
              f"{f(r['soc_voltage_path']['err_end_pct'], 2)} %); failed: "
              f"{', '.join(k for k, v in checks[name].items() if not v) or 'none'}")  # fmt: skip
        if "misset_sensor_limit" in r:
            lim = r["misset_sensor_limit"]
            lo, hi = lim["consistent_factor_range"]
            end = " (the end of the factors tried)" if lim["range_reaches_grid_end"] else ""
            print(f"{'':34s} mis-set readings: hA x {f(lo, 2)}-{f(hi, 2)}{end} explain every one "
                  f"(true x {lim['true_factor']:g}); any estimator is >= "
                  f"{f(lim['minimax_rmse_k'])} K RMSE off for one of them")  # fmt: skip
    c = results["cost"]
    print(f"\ncost per tick (predict + update), median {c['estimator_median_us']:.1f} us, p90 "
          f"{c['estimator_p90_us']:.1f} us; one Tecm.step {c['tecm_step_us']:.2f} us "
          f"(ratio {c['ratio_to_tecm_step']:.1f}); filterpy's looped UKF on the same model "
          f"{c['filterpy_ukf_loop_us']:.0f} us; load average {c['load_average']}")  # fmt: skip


def markdown(results: dict[str, Any]) -> str:
    """The README's tables: temperature per drive and case, then SOC, then cost."""

    def f(x, d=3):
        return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"

    step = results["sensor_step_k"]

    lines = [
        "RMSE (max) in K; r ratio dev = max over t >= 10 min of |(r mis-set / r nominal) x 1.3"
        " - 1|; start error = estimator's (and open loop's) start temperature - truth.",
        "",
        "| drive | pack, hA | nominal: sensor / open loop / estimate RMSE (max) [K] | "
        "mis-set: open loop / estimate RMSE [K], r ratio dev | realistic sensor, nominal / "
        "mis-set cell: sensor / open loop / estimate RMSE [K] | start error [K] |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in results["drives"].items():
        n, m = r["nominal"]["temperature_k"], r["misset"]["temperature_k"]
        rn, rm = r["real_nominal"]["temperature_k"], r["real_misset"]["temperature_k"]
        lines.append(
            f"| {name} | {r['pack']}, {r['cooling_w_per_k']:g} | {f(n['sensor']['rmse'])} / "
            f"{f(n['open_loop']['rmse'])} / **{f(n['estimate']['rmse'])}** "
            f"({f(n['estimate']['max'])}) | {f(m['open_loop']['rmse'])} / "
            f"**{f(m['estimate']['rmse'])}**, {f(100 * r['r_ratio_max_dev'], 2)} % | "
            f"{f(rn['sensor']['rmse'])} / {f(rn['open_loop']['rmse'])} / "
            f"**{f(rn['estimate']['rmse'])}**; {f(rm['open_loop']['rmse'])} / "
            f"**{f(rm['estimate']['rmse'])}** | "
            f"{f(r['nominal']['start_temp_error_k'], 2)} |"
        )
    lines += [
        "",
        "| drive | BMS SOC: within 1 % after [s], max error after 60 s (BMS's own) [%] | "
        "voltage only: within 1 % after [s], error at 10 min / end [%], true SOC range [%] |",
        "|---|---|---|",
    ]
    for name, r in results["drives"].items():
        b, v, path = r["soc_bms"]["soc_pct"], r["soc_voltage"]["soc_pct"], r["soc_voltage_path"]
        lo, hi = path["soc_true_range_pct"]
        lines.append(
            f"| {name} | {f(b['time_to_1pct_s'], 0)}, {f(b['max_error_after_60s'], 2)} "
            f"({f(b['bms_max_error_after_60s'], 2)}) | {f(v['time_to_1pct_s'], 0)}, "
            f"{f(path.get('err_10min_pct'), 2)} / {f(path['err_end_pct'], 2)}, "
            f"{lo:.0f}-{hi:.0f} |"
        )
    limits = {n: r["misset_sensor_limit"] for n, r in results["drives"].items()
              if "misset_sensor_limit" in r}  # fmt: skip
    if limits:
        lines += [
            "",
            f"| cooled drive, mis-set hA | hA factors that explain every {step:g} degC reading "
            "(true) | "
            "RMSE no estimator can beat for all of them [K] | the estimate [K] |",
            "|---|---|---|---|",
        ]
        for name, lim in limits.items():
            lo, hi = lim["consistent_factor_range"]
            est = results["drives"][name]["misset"]["temperature_k"]["estimate"]["rmse"]
            end = " or more" if lim["range_reaches_grid_end"] else ""
            lines.append(
                f"| {name} | {f(lo, 2)}-{f(hi, 2)}{end} ({lim['true_factor']:g}) | "
                f"{f(lim['minimax_rmse_k'])} | {f(est)} |"
            )
    lines += [
        "",
        f"{step:g} degC sensor with {NOISY_NOISE_K:g} K white noise: RMSE (max) [K], and the readings "
        "that flickered (a one-step change undone within `flicker_window_s`), the first of "
        "which turns auto's edge update soft.",
        "",
        "| drive | flickers | nominal: sensor / open loop / estimate | nominal, edge update "
        "throughout | mis-set: open loop / estimate |",
        "|---|---|---|---|---|",
    ]
    for name, r in results["drives"].items():
        n, m = r["noisy_nominal"]["temperature_k"], r["noisy_misset"]["temperature_k"]
        e = r["noisy_nominal_edge"]["temperature_k"]["estimate"]
        lines.append(
            f"| {name} | {r['noisy_nominal']['counters']['flickers']} | "
            f"{f(n['sensor']['rmse'])} / {f(n['open_loop']['rmse'])} / "
            f"**{f(n['estimate']['rmse'])}** ({f(n['estimate']['max'])}) | "
            f"{f(e['rmse'])} ({f(e['max'])}) | {f(m['open_loop']['rmse'])} / "
            f"**{f(m['estimate']['rmse'])}** |"
        )
    lines += [
        "",
        "Temperature 1-sigma against the truth, all drives pooled (a Gaussian's: 0.046, 0.0027,"
        " 0.67):",
        "",
        "| case | ticks beyond 2 sigma | beyond 3 sigma | median abs(error)/sigma, per drive |",
        "|---|---|---|---|",
    ]
    for case, c in results["sigma_calibration"].items():
        lo, hi = c["median_abs_z_range"]
        lines.append(f"| {case} | {f(c['beyond_2_sigma'])} | {f(c['beyond_3_sigma'])} | "
                     f"{f(lo, 2)}-{f(hi, 2)} |")  # fmt: skip
    c = results["cost"]
    lines += [
        "",
        "| cost per tick | median [us] |",
        "|---|---|",
        f"| estimator predict + update (all nominal ticks) | {c['estimator_median_us']:.0f} "
        f"(p90 {c['estimator_p90_us']:.0f}) |",
        f"| one `Tecm.step`, same run | {c['tecm_step_us']:.1f} |",
        f"| filterpy's looped `UnscentedKalmanFilter`, same model | "
        f"{c['filterpy_ukf_loop_us']:.0f} |",
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drives", type=Path, default=ROOT / "out" / "reference-drives")
    ap.add_argument("--split", nargs="+", default=["test"], choices=("train", "val", "test"))
    ap.add_argument("--only", nargs="+", help="drive names (default: all of the split)")
    ap.add_argument("--offcentre", action="store_true", help="add the off-centre start drives")
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "estimator-bench")
    ap.add_argument("--config", type=Path, help="estimator settings YAML over the defaults")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sensor-step", type=float, default=1.0, metavar="K",
                    help="the sensor's step but for the realistic one's 1 degC (default 1)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "estimator.json")
    args = ap.parse_args()
    base = EstimatorConfig()
    if args.config:
        from packtherm.drivers.yaml_file import read_yaml_mapping

        base = base.replace(**read_yaml_mapping(args.config, SystemExit))
    if not args.sensor_step > 0:
        raise SystemExit(f"--sensor-step must be > 0, got {args.sensor_step}")
    base = base.replace(sensor_step_k=args.sensor_step)
    cell = load_cell_parameters(CELL)
    recs = load_records(args.drives, args.split)
    if args.only:
        recs = [r for r in recs if r["name"] in set(args.only)]
    if args.offcentre:
        recs += build_offcentre(args.work)
    results: dict[str, Any] = {
        "drives": {},
        "splits": args.split,
        "sensor_step_k": args.sensor_step,
        "drives_dir": _shown(args.drives),
    }
    for k, rec in enumerate(recs):
        t0 = time.perf_counter()
        results["drives"][rec["name"]] = run_drive(rec, args.drives, base, cell, args.seed + k)
        print(f"[{rec['name']}] {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    costs = [r["nominal"]["cost_per_tick_us"] for r in results["drives"].values()]
    ticks = sum(c["ticks"] for c in costs)
    step_us = tecm_step_cost_us(cell)
    loop_us = filterpy_loop_cost_us(cell)
    med = statistics.median([c["median"] for c in costs])
    results["cost"] = {
        "estimator_median_us": med,
        "estimator_p90_us": statistics.median([c["p90"] for c in costs]),
        "ticks": ticks,
        "tecm_step_us": step_us,
        "ratio_to_tecm_step": med / step_us,
        "filterpy_ukf_loop_us": loop_us,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "note": "median over drives of each drive's median per-tick wall time, same run",
    }
    results["sigma_calibration"] = sigma_calibration(results["drives"])
    checks = check(results)
    results["checks"] = checks
    results["targets"] = TARGETS
    results["config"] = base.to_dict()
    results["command"] = "python bench/bench_estimator.py " + " ".join(sys.argv[1:])
    results["all_hold"] = all(all(c.values()) for c in checks.values()) and (
        med <= TARGETS["cost_median_us"]
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1, default=float) + "\n")
    print_tables(results, checks)
    md = args.out.with_suffix(".md")
    md.write_text(markdown(results) + "\n")
    print(f"wrote {args.out} and {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
