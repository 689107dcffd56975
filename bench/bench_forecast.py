"""NARX forecaster benchmark: the forecast targets on the held-out reference drives.

    python bench/bench_forecast.py [--manifest out/reference-drives/manifest.json]
                                   [--model deploy/models/narx-city-bus.npz] [--update-card]

Needs the reference-drive set (`make training-data`, or `tools/reference_drives.py`).

1. Training time: the shipped recipe (`packtherm train` defaults) refitted on the whole
   train split, checked against the shipped model file (same data, same seeds, same
   weights), and the same recipe on the first 10 h of the train split at every sample
   (row stride 1), both timed on this machine (torch, 1 thread).
2. The paper's form (`--preset paper`: pack I, U, speed, acceleration, SOC, pedal, the
   absolute temperature fed back, delays 1:2, 7 ReLU units, LM) trained on the same split.
3. Every test drive, forecasts from every 10 s (from 60 s on) 60 and 120 s ahead by: the
   shipped NARX, the paper-form NARX and TECM-forward under every scenario, persistence
   and trend, all from the same start (`evaluation.TruthStart`: the true temperature until
   the Kalman estimator is merged).
4. Forecast cost: the median `Forecaster.forecast` time per forecaster and scenario, and
   the NARX closed loop alone; the baseline of the same run is TECM-forward's forecast.

Writes bench/results/forecast.json and prints the comparison in the paper's Table 12 form
(paper figures beside) and the target checks. `--update-card` copies the test figures into
the model card (deploy/models/narx-city-bus.json).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.deploy import DEFAULT_CELL, DEFAULT_MODEL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.drive_sets import load_manifest
from packtherm.drivers.model_file import load_model
from packtherm.models.forecast import closed_loop
from packtherm.models.forecast.channels import feature_matrix
from packtherm.models.forecast.dataset import of_split
from packtherm.models.forecast.evaluation import TruthStart, evaluate_drive, score
from packtherm.models.forecast.forecaster import Forecaster
from packtherm.models.forecast.network import NarxSpec
from packtherm.models.forecast.scenarios import ONBOARD_SCENARIOS, SCENARIOS
from packtherm.models.forecast.train_lm import TrainSettings, fit
from packtherm.service.commands.train import PRESETS
from packtherm.service.offline.forecast_report import PAPER_TABLE12

ROOT = Path(__file__).resolve().parents[1]
ONBOARD = "heat-average"  # the scenario the service uses (chosen on the val split)
HORIZONS = (60, 120)


def timed_fit(spec: NarxSpec, drives, settings: TrainSettings):
    t0, c0 = time.perf_counter(), time.process_time()
    res = fit(spec, drives, settings)
    return res, time.perf_counter() - t0, time.process_time() - c0


def first_hours(drives, hours: float):
    out, total = [], 0.0
    for d in drives:
        if total >= hours * 3600:
            break
        out.append(d)
        total += len(d)
    return out, total / 3600


def closed_loop_cost(model, drive, n0: int, repeat: int = 300) -> float:
    """Median seconds of `closed_loop.run_one` on one origin's true inputs."""
    spec = model.spec
    dmax, p = spec.max_input_delay, spec.max_feedback_delay
    x_ext = feature_matrix(spec.inputs, drive.raw[n0 + 1 - dmax : n0 + 121], drive.ctx)
    args = (model, x_ext, drive.temp_c[n0 - p + 1 : n0 + 1], drive.ambient_c[n0 - p + 1 : n0 + 1],
            drive.ambient_c[n0 + 1 : n0 + 121], drive.cooling_w_per_k)  # fmt: skip
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        closed_loop.run_one(*args)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def row(scores: dict[str, Any], key: str, h: int = 120) -> dict[str, Any]:
    return scores[key][str(h)]


def check_targets(report: dict[str, Any], narx: str) -> dict[str, Any]:
    """The forecast targets, per test drive, for the shipped NARX."""
    out: dict[str, Any] = {"drives": {}}
    ok_all = True
    for name, d in report["drives"].items():
        s = d["scores"]
        o = row(s, f"{narx}|oracle")
        b = row(s, f"{narx}|{ONBOARD}")
        pers, trend = row(s, "persistence|-"), row(s, "trend|-")
        bus = d["info"]["cycle"] == "bus-route"
        risen = d["rise_k"] >= 1.0
        checks = {
            "oracle_mse_le_0.001": o["mse_k2"] <= 1e-3,
            "oracle_max_le_0.25": o["max_abs_k"] <= 0.25,
        }
        if risen:
            checks["oracle_skill_ge_0.9"] = (o["skill"] or 0) >= 0.9
        if bus and risen:
            checks["onboard_skill_ge_0.5"] = (b["skill"] or 0) >= 0.5
            checks["onboard_beats_persistence"] = b["mse_k2"] < pers["mse_k2"]
            checks["onboard_beats_trend"] = b["mse_k2"] < trend["mse_k2"]
        if not bus:
            checks["onboard_no_worse_than_persistence"] = b["mse_k2"] <= pers["mse_k2"]
        out["drives"][name] = checks
        ok_all &= all(checks.values())
    out["all_drives_met"] = ok_all
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--manifest", type=Path, default=ROOT / "out" / "reference-drives" / "manifest.json"
    )
    ap.add_argument("--model", type=Path, default=bundled(DEFAULT_MODEL))
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "forecast.json")
    ap.add_argument("--update-card", action="store_true")
    args = ap.parse_args()
    if not args.manifest.is_file():
        print(
            f"no reference drives at {args.manifest}: run `make training-data` first",
            file=sys.stderr,
        )
        return 2
    cell = load_cell_parameters(bundled(DEFAULT_CELL))
    shipped = load_model(args.model)
    drives = load_manifest(args.manifest)
    train, val, test = (of_split(drives, s) for s in ("train", "val", "test"))

    # 1. training time and reproducibility of the shipped model
    spec = shipped.spec
    refit, wall_full, cpu_full = timed_fit(spec, train + val, TrainSettings())
    same = float(np.max(np.abs(refit.model.w1 - shipped.w1)))
    ten, hours = first_hours(train, 10.0)
    ten_fit, wall_10h, cpu_10h = timed_fit(spec, ten + val, TrainSettings(row_stride=1))
    # 2. the paper's form
    paper_spec = NarxSpec(**PRESETS["paper"])
    paper, wall_paper, _ = timed_fit(paper_spec, train + val, TrainSettings(row_stride=1))
    paper_model = paper.model
    training = {
        "shipped_recipe_full_train": {"hours": sum(len(d) for d in train) / 3600, "wall_s": wall_full,
                                      "cpu_s": cpu_full, "max_weight_diff_to_shipped": same},
        "shipped_recipe_10h_stride1": {"hours": hours, "drives": len(ten), "wall_s": wall_10h,
                                       "cpu_s": cpu_10h,
                                       "val_closed_loop_mse_k2": ten_fit.model.metadata["training"]["val_closed_loop_mse_k2"]},
        "paper_form": {"wall_s": wall_paper,
                       "val_closed_loop_mse_k2": paper_model.metadata["training"]["val_closed_loop_mse_k2"],
                       "restarts": paper.restarts},
    }  # fmt: skip

    # 3. evaluation on the test drives
    narx = shipped.name
    runs = []
    for d in test:
        fcs = [
            Forecaster(shipped, cell, d.pack, d.cooling_w_per_k),
            Forecaster(paper_model, cell, d.pack, d.cooling_w_per_k, label="narx-paper-form"),
            Forecaster("tecm-forward", cell, d.pack, d.cooling_w_per_k),
            Forecaster("persistence", cell, d.pack, d.cooling_w_per_k),
            Forecaster("trend", cell, d.pack, d.cooling_w_per_k),
        ]
        t = time.perf_counter()
        runs.append(evaluate_drive(d, fcs, SCENARIOS, TruthStart(d, cell), 120, 10, 60))
        print(
            f"{d.name}: {len(runs[-1].origins)} origins in {time.perf_counter() - t:.1f} s",
            flush=True,
        )
    scores = score(runs, HORIZONS)

    # 4. cost
    cost = {k: v["120"]["compute_s_median"] for k, v in scores["overall"].items()}
    d0 = test[0]
    loop = {"narx-heat closed loop (run_one)": closed_loop_cost(shipped, d0, 300),
            "narx-paper-form closed loop (run_one)": closed_loop_cost(paper_model, d0, 300)}  # fmt: skip
    baseline = cost["tecm-forward|oracle"]

    report = {"schema": "packtherm.bench-forecast/1", "model": str(args.model.relative_to(ROOT)),
              "start": "truth temperature; TECM state of an open-loop TECM run re-anchored to it",
              "onboard_scenario": ONBOARD, "training": training,
              "cost_s_median": cost, "closed_loop_s_median": loop,
              "baseline": {"tecm-forward|oracle": baseline},
              "cost_ratio_to_tecm_forward": {k: v / baseline for k, v in {**cost, **loop}.items()},
              **scores}  # fmt: skip
    report["best_onboard"] = {
        n: min(ONBOARD_SCENARIOS, key=lambda sc, d=d: row(d["scores"], f"{narx}|{sc}")["mse_k2"])
        for n, d in report["drives"].items()
    }
    report["targets"] = check_targets(report, narx)
    report["targets"]["forecast_median_le_0.5ms"] = (
        cost[f"{narx}|{ONBOARD}"] <= 5e-4 and cost[f"{narx}|oracle"] <= 5e-4
    )
    report["targets"]["training_10h_le_120s"] = wall_10h <= 120
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print_tables(report, narx)
    if args.update_card:
        card_path = args.model.with_suffix(".json")
        card = json.loads(card_path.read_text())
        card["test"] = {
            "bench": "bench/bench_forecast.py", "onboard_scenario": ONBOARD,
            "drives": {n: {k: row(d["scores"], k) for k in (f"{narx}|oracle", f"{narx}|{ONBOARD}", "persistence|-")}
                       for n, d in report["drives"].items()},
        }  # fmt: skip
        card_path.write_text(json.dumps(card, indent=1) + "\n")
    return 0


def print_tables(report: dict[str, Any], narx: str) -> None:
    keys = [f"{narx}|oracle", "tecm-forward|oracle", f"{narx}|{ONBOARD}", f"tecm-forward|{ONBOARD}",
            "narx-paper-form|oracle", "persistence|-", "trend|-"]  # fmt: skip
    short = {f"{narx}|oracle": "NARX orc", "tecm-forward|oracle": "TECM orc",
             f"{narx}|{ONBOARD}": "NARX onb", f"tecm-forward|{ONBOARD}": "TECM onb",
             "narx-paper-form|oracle": "paper orc", "persistence|-": "persist", "trend|-": "trend"}  # fmt: skip
    print("\n120 s ahead, per test drive: MSE [K^2] / max [K] / skill  (orc = true future inputs, "
          f"onb = onboard scenario '{ONBOARD}')")  # fmt: skip
    print(
        f"{'drive':32s} {'rise':>5s} "
        + " ".join(f"{short[k]:>21s}" for k in keys)
        + "  best onboard"
    )
    for name, d in report["drives"].items():
        cells = []
        for k in keys:
            m = row(d["scores"], k)
            sk = "-" if m["skill"] is None else f"{m['skill']:.3f}"
            cells.append(f"{m['mse_k2']:8.5f}/{m['max_abs_k']:5.3f}/{sk:>6s}")
        best = report["best_onboard"][name]
        print(
            f"{name:32s} {d['rise_k']:5.2f} " + " ".join(f"{c:>21s}" for c in cells) + f"  {best}"
        )
    o = report["overall"]
    print("\nTable 12 form, all test drives pooled, 120 s ahead (paper: bus cycle, 2 min ahead)")
    cols = [("paper TECM", PAPER_TABLE12["TECM"]), ("paper ANN", PAPER_TABLE12["ANN"])]
    for k in keys:
        m = row(o, k)
        cols.append((short[k], {"max_abs_k": m["max_abs_k"], "mean_abs_k": m["mean_abs_k"],
                                "mse_k2": m["mse_k2"], "compute_s": m["compute_s_median"]}))  # fmt: skip
    print(f"{'':28s}" + "".join(f"{c:>11s}" for c, _ in cols))
    for label, key, fmt in (("Max. temperature diff. (K)", "max_abs_k", "{:11.3f}"),
                            ("Average temperature diff. (K)", "mean_abs_k", "{:11.4f}"),
                            ("MSE (K^2)", "mse_k2", "{:11.5f}"),
                            ("Calculation time (s)", "compute_s", "{:11.2e}")):  # fmt: skip
        print(f"{label:28s}" + "".join(fmt.format(v[key]) for _, v in cols))
    t = report["training"]
    print(f"\ntraining: shipped recipe on {t['shipped_recipe_full_train']['hours']:.1f} h "
          f"{t['shipped_recipe_full_train']['wall_s']:.1f} s (weights vs shipped file: max diff "
          f"{t['shipped_recipe_full_train']['max_weight_diff_to_shipped']:.1e}); on "
          f"{t['shipped_recipe_10h_stride1']['hours']:.1f} h at every sample "
          f"{t['shipped_recipe_10h_stride1']['wall_s']:.1f} s; paper form {t['paper_form']['wall_s']:.1f} s")  # fmt: skip
    c = report["cost_s_median"]
    print(
        "median cost per forecast: "
        + ", ".join(f"{k} {v * 1e3:.3f} ms" for k, v in c.items() if k.startswith(narx))
    )
    print(
        "closed loop alone: "
        + ", ".join(f"{k} {v * 1e3:.3f} ms" for k, v in report["closed_loop_s_median"].items())
    )
    print(
        f"baseline TECM-forward (oracle) {report['baseline']['tecm-forward|oracle'] * 1e3:.3f} ms"
    )
    tg = report["targets"]
    print("\ntargets: " + ("all met" if tg["all_drives_met"] else "NOT all met"))
    for name, checks in tg["drives"].items():
        bad = [k for k, v in checks.items() if not v]
        print(f"  {name:32s} {'ok' if not bad else 'FAILS ' + ', '.join(bad)}")
    print(
        f"  forecast <= 0.5 ms median: {tg['forecast_median_le_0.5ms']}; training 10 h <= 120 s: "
        f"{tg['training_10h_le_120s']}"
    )


if __name__ == "__main__":
    sys.exit(main())
