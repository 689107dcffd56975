"""`packtherm reference sanity`: print the physics cell's plausibility numbers
(`packtherm.models.reference.sanity`)."""

from __future__ import annotations

import argparse
import time

from packtherm.models.reference import dfn
from packtherm.models.reference import parameters as ref
from packtherm.models.reference import sanity as sn
from packtherm.service.commands.reference.common import add_physics_option, require_pybamm


def register(rsub: argparse._SubParsersAction) -> None:
    s = rsub.add_parser("sanity", help="print capacity, resistance and dOCV/dT checks")
    s.add_argument("--model", choices=dfn.MODEL_KINDS, default=dfn.DEFAULT_MODEL)
    add_physics_option(s)
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    require_pybamm()
    t0 = time.perf_counter()
    n = sn.sanity_numbers(args.model, args.physics)
    print(
        f"reference cell: PyBaMM {args.model}, Prada2013 LFP scaled to {ref.CAPACITY_AH:g} Ah, "
        f"physics {args.physics} (electrode area {ref.electrode_area_m2(args.physics):.3f} m2), "
        f"m c = {ref.thermal_mass_j_per_k(args.physics):.1f} J/K"
    )
    print(
        f"\ncapacity at 25 degC, CC discharge from SOC 1 (OCV {ref.VOLTAGE_MAX_V} V) to "
        f"{ref.VOLTAGE_MIN_V} V, hA 10 W/K:"
    )
    print("  C-rate  current_a  capacity_ah  of_nominal_pct  energy_wh")
    for rate, (cap, wh) in n["capacity"].items():
        print(
            f"  {rate:6.2f}  {rate * ref.CAPACITY_AH:9.1f}  {cap:11.3f}  "
            f"{100 * cap / ref.CAPACITY_AH:14.1f}  {wh:9.2f}"
        )
    print("\n10 s discharge-pulse resistance (OCV - V(10 s)) / I at SOC 0.5, isothermal, mOhm")
    print("(in brackets: the resistance 1 ms into the pulse):")
    print(
        "  temp_c "
        + "".join(f"{f'{r:g}C ({r * ref.CAPACITY_AH:g} A)':>22}" for r in sn.PULSE_C_RATES)
    )
    for temp in sn.TEMPS_C:
        cells = "".join(
            f"{f'{r10 * 1e3:.3f} ({r1 * 1e3:.3f})':>22}"
            for (r1, r10) in (n["resistance"][(temp, r)] for r in sn.PULSE_C_RATES)
        )
        print(f"  {temp:6.0f} {cells}")
    print(f"\n10 s 1C ({ref.CAPACITY_AH:g} A) discharge-pulse resistance vs SOC, isothermal, mOhm:")
    print("  temp_c " + "".join(f"{f'SOC {s:g}':>10}" for s in sn.PULSE_SOC))
    for temp in sn.TEMPS_C:
        cells = "".join(f"{n['resistance_soc'][(temp, s)] * 1e3:10.3f}" for s in sn.PULSE_SOC)
        print(f"  {temp:6.0f} {cells}")
    print("\nentropic coefficient dOCV/dT at rest, mV/K:")
    entropic = list(n["entropic"].items())
    for part in (entropic[:7], entropic[7:]):
        print("  " + "  ".join(f"SOC {s:4.2f}: {v * 1e3:+.3f}" for s, v in part))
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    return 0
