"""Kalman-corrected TECM against physics the cell file was not identified on.

    python bench/bench_estimator.py [--data DIR] [--split test|tune ...] [--only NAME ...]
                                    [--config FILE.yaml] [--out FILE]

Reads the estimator test set (`tools/estimator_testset.py`; default the committed,
gzipped copy in tests/data/reference/physics): per parameterisation of the physics cell,
the cell file `packtherm identify` made from that physics' own HPPC, and drives of that
physics (their manifest says which are `tune`, which `test`: settings were chosen on tune
drives only). On every drive of the chosen split(s) it runs the estimator and the
open-loop TECM (`packtherm.models.estimation.replay.replay_drive`, what `packtherm
estimate` runs) with a 1 degC sensor and the BMS SOC (truth + a 0.5 % Gauss-Markov error
of 600 s, 0.5 % resolution), in four cases:

- a: the cell identified from that physics;
- b: the bundled cell (identified from another physics): a wrong cell;
- c: (a) mis-set r=1.3, capacity=0.9, and cooling=0.5 on cooled drives, given to both;
- d: (a) with the realistic sensor (0.1 K noise before the 1 degC quantisation, +0.3 K
  offset the estimator learns from a 0.5 K prior, 20 s lag, a 60 s dropout at 40 % of
  the drive).

Targets (issue 27), every drive and case: RMSE_estimate <= min(RMSE_open_loop,
RMSE_sensor) + 0.01 K; the estimate's sigma honest for temperature and SOC (ticks beyond 3
sigma <= 2 %, median |error| / sigma <= 1.5). Case a on the high-load (160S5P) drives:
RMSE <= 0.06 K, max <= 0.2 K. Case c: RMSE <= max(0.1 K, 1.2 x what no estimator can beat
given the 1 degC readings, `consistency.cooling_consistency`: every hA factor whose TECM
stays within a margin of every reading's band, the margin being the case-a open loop's
own largest error on that drive), 3x better than its open loop where that is 0.3 K or
worse, the learned resistance factor (c over a) within 2 % of 1/1.3 from 10 minutes on.
Cost: the median per-tick predict + update over the case-a ticks, <= 25x one `Tecm.step`
of the same cell timed in the same run (3,000 steps after each drive, the median over
drives: a yardstick timed once at the end had swung the ratio from 19x to 27x between
runs of the same code).

Writes bench/results/estimator.json (and .md beside it: the tables docs/estimator.md
shows) and prints them.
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
from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.estimation import EstimatorConfig
from packtherm.models.estimation.consistency import cooling_consistency
from packtherm.models.estimation.perturb import perturb_cell
from packtherm.models.estimation.replay import BmsSpec, Perturbation, SensorSpec, replay_drive

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from results_sections.estimator import CASES, markdown  # noqa: E402  (the tables as docs show them)

DATA = ROOT / "tests" / "data" / "reference" / "physics"
BUNDLED = bundled(DEFAULT_CELL)
BMS = BmsSpec(error_sigma_pct=0.5, error_tau_s=600.0, resolution_pct=0.5)
REAL_NOISE_K, REAL_OFFSET_K, REAL_LAG_S, REAL_DROPOUT_S, LEARN_OFFSET_K = 0.1, 0.3, 20.0, 60.0, 0.5
MISSET_R, MISSET_CAPACITY, MISSET_COOLING = 1.3, 0.9, 0.5
TARGETS = {
    "best_source_slack_k": 0.01,
    "beyond_3_sigma": 0.02,
    "median_abs_z": 1.5,
    "a_high_load_rmse_k": 0.06,
    "a_high_load_max_k": 0.2,
    "c_rmse_floor_k": 0.1,
    "c_bound_factor": 1.2,
    "c_open_loop_ratio": 3.0,
    "c_open_loop_ratio_from_k": 0.3,
    "c_r_ratio_tolerance": 0.02,
    "cost_ratio_to_tecm_step": 25.0,
}
HIGH_LOAD_PACK = "160S5P"  # cells to ~4.7C
LIMIT_MARGIN_FLOOR_K = 0.05


def load_set(data: Path, splits: list[str], only: list[str] | None) -> tuple[dict, list[dict]]:
    manifest = data / "manifest.json"
    if not manifest.is_file():
        raise SystemExit(f"{manifest}: no manifest (build it with tools/estimator_testset.py)")
    m = json.loads(manifest.read_text())
    rows = [r for r in m["drives"] if r["split"] in splits and (not only or r["name"] in only)]
    if not rows:
        raise SystemExit(
            f"{data}: no drive of split(s) {splits}" + (f" named {only}" if only else "")
        )
    return m, rows


def cases(rec: dict[str, Any], duration_s: float, own: CellParameters, wrong: CellParameters):
    """name -> (cell, sensor, estimator settings, perturbation) of one drive."""
    cooled = rec["cooling_w_per_k"] > 0
    misset = Perturbation(MISSET_R, MISSET_CAPACITY, MISSET_COOLING if cooled else 1.0)
    a = 0.4 * duration_s
    real = SensorSpec(1.0, REAL_NOISE_K, REAL_LAG_S, REAL_OFFSET_K, ((a, a + REAL_DROPOUT_S - 1),))
    real_cfg = {"sensor_step_k": 1.0, "sensor_noise_k": REAL_NOISE_K, "sensor_lag_s": REAL_LAG_S,
                "sensor_offset_sigma_k": LEARN_OFFSET_K}  # fmt: skip
    plain = SensorSpec(1.0)
    return {
        "a": (own, plain, {}, Perturbation()),
        "b": (wrong, plain, {}, Perturbation()),
        "c": (own, plain, {}, misset),
        "d": (own, real, real_cfg, Perturbation()),
    }


def run_drive(rec, data: Path, base: EstimatorConfig, cells: dict, wrong, seed: int):
    log = read_drive_log(data / rec["csv"])
    pack = PackLayout.parse(rec["pack"])
    t = log["time_s"]
    own = cells[rec["physics"]]
    out: dict[str, Any] = {k: rec[k] for k in ("physics", "split", "pack", "cooling_w_per_k",
                                               "ambient_c", "driver", "cycle", "temp_rise_k")}  # fmt: skip
    out["duration_s"] = float(t[-1] - t[0])
    out["high_load"] = rec["pack"] == HIGH_LOAD_PACK
    tables = {}
    for name, (cell, sensor, over, pert) in cases(rec, out["duration_s"], own, wrong).items():
        res = replay_drive(log, cell, pack, rec["cooling_w_per_k"], base.replace(**over), sensor,
                           BMS, pert, 0.0, seed)  # fmt: skip
        tables[name] = res.table
        out[name] = res.report
    ratio = tables["c"]["r_scale_est"] / tables["a"]["r_scale_est"]
    late = tables["c"]["time_s"] - t[0] >= 600.0
    dev = np.abs(ratio[late] * MISSET_R - 1.0)
    out["c_r_ratio_max_dev"] = float(np.max(dev)) if dev.size else math.nan
    if rec["cooling_w_per_k"] > 0:
        out["c_sensor_limit"] = sensor_limit(log, own, pack, rec, tables["c"], out["a"])
    return out


def sensor_limit(log, cell, pack, rec, tab, report_a) -> dict[str, Any]:
    """What case c's 1 degC readings can say about hA: the consistent factors and the error
    no estimator can avoid for all of them, each hypothesis given the true resistance and
    the mis-set capacity and hA; the margin outside a band is the cell file's own error."""
    margin = max(LIMIT_MARGIN_FLOOR_K, report_a["temperature_k"]["open_loop"]["max"])
    lim = cooling_consistency(
        perturb_cell(cell, 1.0, MISSET_CAPACITY), pack, rec["cooling_w_per_k"] * MISSET_COOLING,
        log["time_s"], log["current_a"], log["ambient_c"], tab["temp_sensor_c"],
        float(log["soc_pct"][0]) / 100.0, float(log["temp_c"][0]), 1.0, margin,
    )  # fmt: skip
    lo, hi = lim.consistent_range
    return {"consistent_factor_range": [lo, hi], "true_factor": 1.0 / MISSET_COOLING,
            "range_reaches_grid_end": bool(lim.consistent[0] or lim.consistent[-1]),
            "minimax_rmse_k": lim.minimax_rmse_k, "pair": list(lim.pair),
            "margin_k": margin}  # fmt: skip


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


def check(r: dict[str, Any]) -> dict[str, bool]:
    """Which targets hold on one drive (names say which case)."""
    tg = TARGETS
    c: dict[str, bool] = {}
    for case in CASES:
        t, s = r[case]["temperature_k"], r[case]["soc_pct"]
        best = min(t["open_loop"]["rmse"], t["sensor"]["rmse"]) + tg["best_source_slack_k"]
        c[f"{case}_not_worse_than_best_source"] = t["estimate"]["rmse"] <= best
        for what, chk in (("temp", t["estimate_sigma_check"]), ("soc", s["estimate_sigma_check"])):
            c[f"{case}_{what}_beyond_3_sigma"] = chk["beyond_3_sigma"] <= tg["beyond_3_sigma"]
            c[f"{case}_{what}_median_z"] = chk["median_abs_z"] <= tg["median_abs_z"]
    a = r["a"]["temperature_k"]["estimate"]
    if r["high_load"]:
        c["a_high_load_rmse"] = a["rmse"] <= tg["a_high_load_rmse_k"]
        c["a_high_load_max"] = a["max"] <= tg["a_high_load_max_k"]
    m = r["c"]["temperature_k"]
    bound = r.get("c_sensor_limit", {}).get("minimax_rmse_k", 0.0)
    c["c_rmse_within_bound"] = m["estimate"]["rmse"] <= max(
        tg["c_rmse_floor_k"], tg["c_bound_factor"] * bound
    )
    if m["open_loop"]["rmse"] >= tg["c_open_loop_ratio_from_k"]:
        ratio = m["open_loop"]["rmse"] / max(m["estimate"]["rmse"], 1e-12)
        c["c_3x_better_than_open_loop"] = ratio >= tg["c_open_loop_ratio"]
    c["c_r_ratio_within_2pct"] = r["c_r_ratio_max_dev"] <= tg["c_r_ratio_tolerance"]
    return c


def pooled(drives: dict[str, Any]) -> dict[str, Any]:
    """Per case, all drives: the worst and pooled figures of the targets."""
    out = {}
    for case in CASES:
        rows = [d[case] for d in drives.values()]
        n = [x["temperature_k"]["estimate"]["samples"] for x in rows]
        out[case] = {
            "drives": len(rows),
            "not_worse_than_best_source": sum(
                d["checks"][f"{case}_not_worse_than_best_source"] for d in drives.values()
            ),
            "worst_excess_over_best_source_k": max(
                x["temperature_k"]["estimate"]["rmse"]
                - min(x["temperature_k"]["open_loop"]["rmse"], x["temperature_k"]["sensor"]["rmse"])
                for x in rows
            ),
        }
        for what, key in (("temp", "temperature_k"), ("soc", "soc_pct")):
            chk = [x[key]["estimate_sigma_check"] for x in rows]
            out[case][f"{what}_beyond_3_sigma_pooled"] = sum(
                c["beyond_3_sigma"] * k for c, k in zip(chk, n, strict=True)
            ) / sum(n)
            out[case][f"{what}_beyond_3_sigma_worst"] = max(c["beyond_3_sigma"] for c in chk)
            out[case][f"{what}_median_z_worst"] = max(c["median_abs_z"] for c in chk)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help=f"test set (default {DATA})")
    ap.add_argument("--split", nargs="+", default=["test"], choices=("tune", "test"))
    ap.add_argument("--only", nargs="+", help="drive names (physics/drive)")
    ap.add_argument("--config", type=Path, help="estimator settings YAML over the defaults")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "estimator.json")
    args = ap.parse_args()
    base = EstimatorConfig()
    if args.config:
        from packtherm.drivers.yaml_file import read_yaml_mapping

        base = base.replace(**read_yaml_mapping(args.config, SystemExit))
    manifest, recs = load_set(args.data, args.split, args.only)
    cells = {p: load_cell_parameters(args.data / c["cell"]) for p, c in manifest["physics"].items()}
    wrong = load_cell_parameters(BUNDLED)
    results: dict[str, Any] = {"splits": args.split, "drives": {}}
    yardstick_us = []  # one Tecm.step, timed after each drive: the same conditions as its ticks
    for k, rec in enumerate(recs):
        t0 = time.perf_counter()
        r = run_drive(rec, args.data, base, cells, wrong, args.seed + k)
        yardstick_us.append(tecm_step_cost_us(wrong, repeats=1))
        r["checks"] = check(r)
        results["drives"][rec["name"]] = r
        missed = [n for n, v in r["checks"].items() if not v]
        print(f"[{rec['name']}] {time.perf_counter() - t0:.1f} s; missed: "
              f"{', '.join(missed) or 'none'}", file=sys.stderr, flush=True)  # fmt: skip
    costs = [r["a"]["cost_per_tick_us"] for r in results["drives"].values()]
    med = statistics.median([c["median"] for c in costs])
    step_us = statistics.median(yardstick_us)
    results["cost"] = {
        "estimator_median_us": med,
        "estimator_p90_us": statistics.median([c["p90"] for c in costs]),
        "ticks": sum(c["ticks"] for c in costs),
        "tecm_step_us": step_us,
        "ratio_to_tecm_step": med / step_us,
        "filterpy_ukf_loop_us": filterpy_loop_cost_us(wrong),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "note": "median over drives of each drive's median per-tick wall time; the step: "
        "median over drives of 3,000 steps timed after each drive",
    }
    results["pooled"] = pooled(results["drives"])
    cost_ok = results["cost"]["ratio_to_tecm_step"] <= TARGETS["cost_ratio_to_tecm_step"]
    results["all_hold"] = cost_ok and all(
        all(r["checks"].values()) for r in results["drives"].values()
    )
    results["targets"] = TARGETS
    results["config"] = base.to_dict()
    results["data"] = (
        str(args.data.relative_to(ROOT)) if args.data.is_relative_to(ROOT) else str(args.data)
    )
    results["command"] = "python bench/bench_estimator.py " + " ".join(sys.argv[1:])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1, default=float) + "\n")
    print(markdown(results))
    print(f"wrote {args.out}; docs/results.md from it: python tools/results_page.py --write")
    return 0


if __name__ == "__main__":
    sys.exit(main())
