"""TECM speed: one step, one hour at 1 Hz (step-wise and vectorised), against PyBaMM.

    python bench/bench_tecm.py [--repeats 7]

Writes bench/results/tecm.json and prints a table. Medians over repeats; the machine is
shared, so compare the ratios, which are measured in the same run:
- `baseline_plain_loop`: a plain-Python 2-RC + lumped-thermal loop with constant
  parameters and forward expressions only (no lookups, no heat integral): the floor a
  Python step can reach here.
- PyBaMM's Thevenin 2-RC (IDAKLU) solving the same hour; its first solve includes model
  set-up and compilation, the re-solve is what a repeated run costs.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def plain_loop(i: np.ndarray) -> float:
    """Baseline: constant-parameter exact RC updates and Euler heat, plain Python."""
    r0, r1, r2, tau1, tau2, mc = 2e-3, 1e-3, 1.5e-3, 10.0, 300.0, 693.0
    e1, e2 = math.exp(-1 / tau1), math.exp(-1 / tau2)
    u1 = u2 = 0.0
    temp = 298.15
    soc = 0.8
    for x in i.tolist():
        u1 = u1 * e1 + r1 * x * (1 - e1)
        u2 = u2 * e2 + r2 * x * (1 - e2)
        temp += (x * x * r0 + u1 * u1 / r1 + u2 * u2 / r2) / mc
        soc -= x / 72000.0
    return temp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=str(HERE / "results" / "tecm.json"))
    args = ap.parse_args()

    cell = load_cell_parameters(bundled(DEFAULT_CELL))
    model = Tecm(cell, PackLayout(1, 1), cooling_w_per_k=0.3)
    from cell_factory import dynamic_profile

    t, i = dynamic_profile()
    s0 = model.rest_state(0.8, 25.0)
    amb = 25.0 + KELVIN

    def step_hour():
        state = s0._replace(current_a=i[0])
        step = model.step
        for x in i[1:].tolist():
            state = step(state, x, 1.0, amb)
        return state

    def vector_hour():
        return model.simulate(t, i, s0, amb)

    single = s0._replace(current_a=20.0)
    n_single = 20000

    def single_steps():
        step = model.step
        for _ in range(n_single):
            step(single, 25.0, 1.0, amb)

    results: dict[str, dict[str, float]] = {}
    results["baseline_plain_loop"] = {
        "hour_s": median_time(lambda: plain_loop(i[1:]), args.repeats)
    }
    results["tecm_step"] = {
        "us_per_step": median_time(single_steps, args.repeats) / n_single * 1e6,
        "hour_s": median_time(step_hour, args.repeats),
    }
    results["tecm_vectorised"] = {"hour_s": median_time(vector_hour, args.repeats)}

    try:
        from cell_factory import constant_cell

        from packtherm.models.reference.thevenin import build_thevenin, solve_thevenin

        const = constant_cell()
        const_model = Tecm(const, PackLayout(1, 1), cooling_w_per_k=0.3)
        ours = const_model.simulate(t, i, const_model.rest_state(0.8, 25.0), amb)
        for label, tol in (
            ("pybamm_thevenin", {}),
            ("pybamm_thevenin_tight", {"rtol": 1e-9, "atol": 1e-10}),
        ):
            rtol_atol = tol or {"rtol": 1e-4, "atol": 1e-6}  # PyBaMM's IDAKLU defaults
            t0 = time.perf_counter()
            sim = build_thevenin(
                t, i, r0_ohm=2e-3, r1_ohm=1e-3, c1_f=10_000.0, r2_ohm=1.5e-3, c2_f=200_000.0,
                ocv_v=lambda soc: 3.0 + 0.4 * soc, docv_dt_v_per_k=-1e-4, capacity_ah=20.0,
                thermal_mass_j_per_k=const.thermal_mass_j_per_k, cooling_w_per_k=0.3,
                initial_soc=0.8, initial_temp_k=amb, **rtol_atol,
            )  # fmt: skip
            ref = solve_thevenin(sim, t)
            first = time.perf_counter() - t0
            resolve = median_time(lambda sim=sim: solve_thevenin(sim, t), args.repeats)
            results[label] = {
                "first_solve_s": first,
                "hour_s": resolve,
                "max_abs_voltage_diff_v": float(
                    np.max(np.abs(ours.voltage_v[1:] - ref["voltage_v"][1:]))
                ),
                "max_abs_temp_diff_k": float(np.max(np.abs(ours.temp_k - ref["temp_k"]))),
                **{k: float(v) for k, v in rtol_atol.items()},
            }
    except ImportError as exc:
        print(f"PyBaMM comparison skipped: {exc}")

    base = results["baseline_plain_loop"]["hour_s"]
    ref_hour = results.get("pybamm_thevenin", {}).get("hour_s")
    for rec in results.values():
        rec["ratio_to_baseline"] = rec["hour_s"] / base
        if ref_hour:
            rec["speedup_vs_pybamm"] = ref_hour / rec["hour_s"]
    out = {"repeats": args.repeats, "profile": "1 h at 1 Hz, one cell", "results": results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")

    print(
        f"{'case':22s} {'us/step':>9s} {'hour [s]':>10s} {'x baseline':>11s} {'x faster than PyBaMM':>21s}"
    )
    for name, rec in results.items():
        us = f"{rec['us_per_step']:.2f}" if "us_per_step" in rec else "-"
        sp = f"{rec['speedup_vs_pybamm']:.1f}" if "speedup_vs_pybamm" in rec else "-"
        print(
            f"{name:22s} {us:>9s} {rec['hour_s']:10.4f} {rec['ratio_to_baseline']:11.2f} {sp:>21s}"
        )
    for name in ("pybamm_thevenin", "pybamm_thevenin_tight"):
        if name in results:
            p = results[name]
            print(
                f"{name}: rtol {p['rtol']:g}, first solve {p['first_solve_s']:.2f} s, agreement "
                f"with TECM {p['max_abs_voltage_diff_v'] * 1e3:.4f} mV, "
                f"{p['max_abs_temp_diff_k'] * 1e3:.4f} mK"
            )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
