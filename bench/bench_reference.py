"""Speed and agreement of the physics reference: DFN vs SPMe on the HPPC run and a drive.

    .venv/bin/python bench/bench_reference.py [--repeat N]

Runs the full HPPC protocol at 25 degC (11.1 h of cell time) and a 30 min stop-and-go
drive of a 160S5P pack (cells up to 4C) with both PyBaMM models; reports the median
wall time of each, the DFN/SPMe time ratio, and how far SPMe's voltage and temperature
are from the DFN's. Writes bench/results/reference.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tools"))

from make_test_reference_data import synthetic_drive  # noqa: E402

from packtherm.models.reference import dfn as rc  # noqa: E402


def _timed(fn, repeat: int):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    import pybamm

    pybamm.set_logging_level("ERROR")
    drive = synthetic_drive(1800)
    cases = {
        "hppc_25c": lambda kind: rc.run_hppc(25.0, 0.0, kind),
        "drive_30min_160s5p": lambda kind: rc.run_profile(
            drive["time_s"], drive["current_a"] / 5, 25.0, 0.0, 0.8, kind=kind
        ),
    }
    rows = []
    for name, fn in cases.items():
        t_dfn, dfn = _timed(lambda fn=fn: fn("DFN"), args.repeat)
        t_spme, spme = _timed(lambda fn=fn: fn("SPMe"), args.repeat)
        dv = spme.voltage_v - dfn.voltage_v
        rows.append(
            {
                "case": name,
                "simulated_s": float(dfn.time_s[-1] - dfn.time_s[0]),
                "dfn_wall_s": t_dfn,
                "spme_wall_s": t_spme,
                "dfn_over_spme": t_dfn / t_spme,
                "spme_minus_dfn_voltage_max_abs_mv": float(np.abs(dv).max() * 1e3),
                "spme_minus_dfn_voltage_rms_mv": float(np.sqrt(np.mean(dv**2)) * 1e3),
                "spme_minus_dfn_temp_max_abs_k": float(np.abs(spme.temp_c - dfn.temp_c).max()),
            }
        )
    out = HERE / "results" / "reference.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(
        json.dumps({"pybamm": pybamm.__version__, "repeat": args.repeat, "rows": rows}, indent=2)
        + "\n"
    )
    print(f"{'case':20} {'sim h':>6} {'DFN s':>7} {'SPMe s':>7} {'ratio':>6} "
          f"{'dV max mV':>9} {'dV rms mV':>9} {'dT max K':>8}")  # fmt: skip
    for r in rows:
        print(
            f"{r['case']:20} {r['simulated_s'] / 3600:6.2f} {r['dfn_wall_s']:7.1f} "
            f"{r['spme_wall_s']:7.1f} {r['dfn_over_spme']:6.2f} "
            f"{r['spme_minus_dfn_voltage_max_abs_mv']:9.2f} "
            f"{r['spme_minus_dfn_voltage_rms_mv']:9.3f} {r['spme_minus_dfn_temp_max_abs_k']:8.3f}"
        )
    print(f"-> {out}")


if __name__ == "__main__":
    main()
