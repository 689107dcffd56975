"""The cost benches: bench/bench_tecm.py (tecm.json) and bench/bench_reference.py
(reference.json)."""

from __future__ import annotations

from .fmt import Json, blocks, g, milli, num, table

TECM_CASES = {
    "tecm_step": "TECM step-wise (1 Hz loop API)",
    "tecm_vectorised": "TECM vectorised",
    "pybamm_thevenin": "PyBaMM Thevenin 2-RC, default tolerances, re-solve",
    "pybamm_thevenin_tight": "PyBaMM Thevenin 2-RC, tight tolerances, re-solve",
    "baseline_plain_loop": "plain-Python 2-RC loop, constant parameters (baseline)",
}


def tecm_row(name: str, rec: Json) -> list[str]:
    """One case: per step, the hour, and the ratios measured in the same run."""
    speedup = rec.get("speedup_vs_pybamm")
    return [
        TECM_CASES.get(name, name), num(rec.get("us_per_step"), 1), milli(rec["hour_s"]),
        num(rec["ratio_to_baseline"], 1), "-" if speedup is None else num(speedup, 1),
    ]  # fmt: skip


def pybamm_row(rec: Json) -> list[str]:
    """One PyBaMM solve: its tolerances, first solve, and agreement with the TECM."""
    return [
        f"{g(rec['rtol'])} / {g(rec['atol'])}",
        num(rec["first_solve_s"]), f"{rec['max_abs_voltage_diff_v'] * 1e3:.2g}",
        f"{rec['max_abs_temp_diff_k'] * 1e3:.2g}",
    ]  # fmt: skip


def tecm(data: Json) -> str:
    """Section: the TECM's speed against a plain loop and PyBaMM."""
    results = data["results"]
    caption = (
        f"`python bench/bench_tecm.py`: the bundled cell, {data['profile']}; medians over "
        f"{data['repeats']} repeats on a shared machine (compare the ratios, measured in the "
        "same run). The baseline is a plain-Python 2-RC + lumped-thermal loop with constant "
        "parameters (the floor a Python step can reach); PyBaMM's Thevenin 2-RC (IDAKLU) solves "
        "the same hour, its re-solve timed. The bench records no targets."
    )
    head = ["case", "us/step", "1 h [ms]", "x baseline", "x faster than PyBaMM re-solve"]
    pybamm = {k: v for k, v in results.items() if k.startswith("pybamm")}
    agreement = table(
        ["PyBaMM rtol / atol", "first solve [s]", "max abs dV to TECM [mV]",
         "max abs dT to TECM [mK]"],
        [pybamm_row(v) for v in pybamm.values()],
    )  # fmt: skip
    return blocks(
        caption, table(head, [tecm_row(k, v) for k, v in results.items()]),
        "PyBaMM's solve against the TECM with the same constant parameters:", agreement,
    )  # fmt: skip


def reference_row(r: Json) -> list[str]:
    """One case: the simulated time, both models' wall time, SPMe's distance from the DFN."""
    return [
        r["case"], num(r["simulated_s"] / 3600), num(r["dfn_wall_s"], 1), num(r["spme_wall_s"], 1),
        num(r["dfn_over_spme"], 1), num(r["spme_minus_dfn_voltage_max_abs_mv"]),
        num(r["spme_minus_dfn_voltage_rms_mv"]), num(r["spme_minus_dfn_temp_max_abs_k"], 3),
    ]  # fmt: skip


def reference(data: Json) -> str:
    """Section: the physics reference's cost, DFN against SPMe."""
    caption = (
        "`python bench/bench_reference.py`: the physics reference's own cost, PyBaMM "
        f"{data['pybamm']}: each case (the full HPPC protocol at one ambient, a stop-and-go "
        "drive of a small pack; named below) solved by the DFN, the reference packtherm "
        "uses, and by SPMe; median "
        f"wall time over {data['repeat']} run(s) and how far SPMe is from the DFN. The bench "
        "records no targets."
    )
    head = [
        "case", "simulated [h]", "DFN [s]", "SPMe [s]", "DFN / SPMe", "SPMe - DFN: V max [mV]",
        "V rms [mV]", "T max [K]",
    ]  # fmt: skip
    return blocks(caption, table(head, [reference_row(r) for r in data["rows"]]))
