"""`packtherm evaluate DRIVE.csv [...] --pack P --cooling W --model MODEL --out DIR`.

Forecasts from every `--every` s of each drive (from `--first` s on) at horizons
`--horizons` with: the NARX model (`--model`, default the bundled one; `--compare`
adds more) under each scenario, TECM-forward on the same scenario inputs, persistence and
trend. Drives are the logs named (all with `--pack` and `--cooling`) and/or those of
`--split` (default test) of a `--manifest`, each with its own pack and cooling. Every
forecast of an origin starts from the true temperature and the TECM state of an open-loop
TECM run re-anchored to it (`evaluation.TruthStart`; the Kalman estimate once merged).

Writes DIR/forecasts.csv, DIR/report.json, DIR/report.md (per forecaster, scenario and
horizon: max and mean |error| K, MSE K^2, R, skill against persistence, compute time per
forecast) and one PNG per drive like the paper's Figures 17-18.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tqdm import tqdm

from packtherm.models.forecast.evaluation import TruthStart, evaluate_drive, score
from packtherm.models.forecast.forecaster import Forecaster
from packtherm.models.forecast.scenarios import SCENARIOS
from packtherm.service.errors import UserError
from packtherm.service.offline import forecast_inputs as fi
from packtherm.service.offline import forecast_report as fr

START = "the true temperature; TECM state from an open-loop TECM run re-anchored to it"


def configure(p: argparse.ArgumentParser) -> None:
    fi.add_drive_options(p, "manifest splits to evaluate (default test)")
    p.add_argument("--model", help=f"NARX model file (default: bundled {fi.DEFAULT_MODEL})")
    p.add_argument("--compare", nargs="+", default=[], metavar="MODEL", help="more NARX models")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--scenarios", default=",".join(SCENARIOS), help=f"default {','.join(SCENARIOS)}"
    )
    p.add_argument("--horizons", default="60,120", help="horizons in s (default 60,120)")
    p.add_argument("--every", type=int, default=10, help="seconds between origins (default 10)")
    p.add_argument("--first", type=int, default=60, help="first origin, s (default 60)")
    p.add_argument("--no-tecm", action="store_true", help="leave out TECM-forward")
    p.add_argument("--no-plots", action="store_true", help="no PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    bad = [s for s in scenarios if s not in SCENARIOS]
    if bad or not scenarios:
        raise UserError(f"--scenarios {args.scenarios!r}: known are {', '.join(SCENARIOS)}")
    horizons = fi.int_list("--horizons", args.horizons, 1)
    fi.positive_int("--every", args.every)
    if args.first < 0:
        raise UserError(f"--first {args.first}: must be >= 0")
    listed, logs = fi.read_drives(args, "test", tuple(args.split or ("test",)))
    cell = fi.cell_of(args)
    model = fi.model_of(args.model)
    extra = [(fi.model_of(p, "--compare"), Path(p).stem) for p in args.compare]
    drives = listed + logs
    horizon = max(horizons)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for d in drives:
        fcs = [Forecaster(model, cell, d.pack, d.cooling_w_per_k)]
        for m, stem in extra:
            fcs.append(Forecaster(m, cell, d.pack, d.cooling_w_per_k, label=f"{m.name}:{stem}"))
        if not args.no_tecm:
            fcs.append(Forecaster("tecm-forward", cell, d.pack, d.cooling_w_per_k))
        fcs += [Forecaster(b, cell, d.pack, d.cooling_w_per_k) for b in ("persistence", "trend")]
        with tqdm(desc=d.name, unit=" origin", disable=args.quiet, leave=False) as bar:
            run_d = evaluate_drive(
                d, fcs, scenarios, TruthStart(d, cell), horizon, args.every, args.first,
                progress=lambda _j: bar.update(1),
            )  # fmt: skip
        if not len(run_d.origins):
            raise UserError(
                f"{d.source}: too short for a {horizon} s forecast after {args.first} s"
            )
        runs.append(run_d)
    report = {
        "schema": "packtherm.forecast-report/1",
        "model": args.model or fi.DEFAULT_MODEL,
        "narx": model.name,
        "start": START,
        "every_s": args.every,
        "first_s": args.first,
        "horizons_s": list(horizons),
        "scenarios": scenarios,
        **score(runs, horizons),
    }
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    fr.write_report_md(out / "report.md", report, horizons)
    fr.write_forecasts_csv(out / "forecasts.csv", runs, horizons)
    best = fr.best_onboard(report["overall"], model.name, horizon) or scenarios[0]
    if not args.no_plots:
        for r in runs:
            fr.plot_drive(out / f"{r.drive.name}.png", r, model.name, horizon, best)
    m = report["overall"][f"{model.name}|{best}"][str(horizon)]
    o = report["overall"].get(f"{model.name}|oracle", {}).get(str(horizon))
    oracle = f", oracle MSE {o['mse_k2']:.5f} K^2" if o else ""
    print(
        f"{len(runs)} drive(s), {model.name} {horizon} s ahead: {best} MSE {m['mse_k2']:.5f} K^2, "
        f"max {m['max_abs_k']:.3f} K, skill {m['skill']:.3f}{oracle}; report in {out / 'report.md'}"
    )
    return 0
