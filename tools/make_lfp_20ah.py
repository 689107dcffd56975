"""Write the representative literature set `lfp-20ah-representative.yaml` (from the repo root).

    python tools/make_lfp_20ah.py

The numbers are representative of a 20 Ah prismatic LiFePO4/graphite cell, built from
cited literature forms (see the `sources` section written into the file). The bundled
default `lfp-20ah.yaml` is identified from HPPC data instead (bench/bench_accuracy.py);
tests use this set as a smooth, known truth with the paper's trends.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from packtherm.drivers.cell_file import save_cell_parameters
from packtherm.models.cell.datasheet import TABLE1_CELL
from packtherm.models.cell.params import CellParameters, butler_volmer_factor_many
from packtherm.models.units import KELVIN, arrhenius_factor

SOC = np.round(np.arange(0.1, 1.01, 0.1), 2)
TEMP_C = np.array([15.0, 25.0, 35.0, 45.0])
CURRENT_A = np.array([10.0, 20.0, 40.0, 60.0])  # 0.5C, 1C, 2C, 3C (paper section 2.1)

# At 25 C and mid SOC: (R_inf, R_ct, I_ref, activation energy J/mol) per resistance.
RESISTANCES = {
    "r0": (2.0e-3, 0.4e-3, 40.0, 20e3),
    "r1": (0.3e-3, 0.9e-3, 30.0, 40e3),
    "r2": (0.5e-3, 0.6e-3, 60.0, 30e3),
}
TAU_S = {"c1": 15.0, "c2": 300.0}  # RC time constants at 25 C, mid SOC, small current

# Open-circuit voltage at 25 C, dense at the steep ends of the LFP curve.
OCV_SOC = [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 1.0]
OCV_25C_V = [2.60, 2.95, 3.12, 3.20, 3.23, 3.25, 3.272, 3.285, 3.292, 3.298, 3.305,
             3.318, 3.332, 3.345, 3.40, 3.48]  # fmt: skip
# Entropic coefficient dOCV/dT (V/K) over OCV_SOC.
DOCV_DT = [-0.40, -0.38, -0.34, -0.30, -0.22, -0.15, -0.08, -0.05, -0.02, -0.02, -0.04,
           -0.06, -0.09, -0.10, -0.11, -0.12]  # fmt: skip


def arrhenius(temp_c: np.ndarray, ea_j_per_mol: float) -> np.ndarray:
    """Resistance scale factor (the inverse of the rate's): rises as temperature falls."""
    return 1.0 / arrhenius_factor(ea_j_per_mol, temp_c + KELVIN)


def soc_factor(soc: np.ndarray) -> np.ndarray:
    """Resistance rise towards low SOC (and a slight one at full charge)."""
    return 1.0 + 0.8 * np.exp(-(soc - 0.1) / 0.12) + 0.05 * np.exp((soc - 1.0) / 0.05)


def build() -> CellParameters:
    s = soc_factor(SOC)[:, None]
    bv: dict[str, np.ndarray] = {}
    tables: dict[str, np.ndarray] = {}
    for name, (r_inf, r_ct, i_ref, ea) in RESISTANCES.items():
        f = s * arrhenius(TEMP_C, ea)[None, :]
        bv[f"{name}_inf_ohm"] = r_inf * f
        bv[f"{name}_ct_ohm"] = r_ct * f
        # Exchange current rises with temperature like the rate constant (I_ref = 2 i0).
        bv[f"{name}_iref_a"] = i_ref / arrhenius(TEMP_C, ea)[None, :] * np.ones_like(s)
        x = CURRENT_A[None, None, :] / bv[f"{name}_iref_a"][:, :, None]
        tables[f"{name}_ohm"] = bv[f"{name}_inf_ohm"][:, :, None] + bv[f"{name}_ct_ohm"][
            :, :, None
        ] * butler_volmer_factor_many(x)
    for cname, rname in (("c1", "r1"), ("c2", "r2")):
        r_small_current = bv[f"{rname}_inf_ohm"] + bv[f"{rname}_ct_ohm"]
        # time constant constant over the grid: C = tau / R(small current) at 25 C, mid SOC
        r_ref = RESISTANCES[rname][0] + RESISTANCES[rname][1]
        bv[f"{cname}_f"] = np.full_like(r_small_current, TAU_S[cname] / r_ref)
        tables[f"{cname}_f"] = np.repeat(bv[f"{cname}_f"][:, :, None], len(CURRENT_A), axis=2)
    ocv_soc = np.array(OCV_SOC)
    docv = np.array(DOCV_DT) * 1e-3
    ocv = np.array(OCV_25C_V)[:, None] + docv[:, None] * (TEMP_C[None, :] - 25.0)
    return CellParameters(
        name="lfp-20ah-representative",
        **TABLE1_CELL.cell_scalars(),
        soc_axis=SOC,
        temp_axis_c=TEMP_C,
        current_axis_a=CURRENT_A,
        current_dependence="butler_volmer",
        tables={k: np.round(v, 9) for k, v in tables.items()},
        butler_volmer={k: np.round(v, 9) for k, v in bv.items()},
        ocv_soc_axis=ocv_soc,
        ocv_temp_axis_c=TEMP_C,
        ocv_v=np.round(ocv, 6),
        docv_dt_v_per_k=docv,
        metadata={
            "description": "Representative 20 Ah prismatic LiFePO4/graphite cell "
            "(placeholder until identified from HPPC data).",
            "sources": {
                "capacity_ah, nominal_voltage_v, voltage_min_v, voltage_max_v, mass_kg, "
                "specific_heat_j_per_kgk": "paper Table 1 (20 Ah LiFePO4 cell, 654 g, "
                "1060 J/kg/K, 2.50-3.65 V)",
                "grid": "paper section 2.1: HPPC at 15-45 C, SOC 0.1-1.0, 0.5C-3C",
                "butler_volmer": "R(|I|) = R_inf + R_ct asinh(x)/x, x = |I|/I_ref, the "
                "symmetric Butler-Volmer charge-transfer overpotential eta = (2RT/F) "
                "asinh(I/2 i0) (Bard & Faulkner, Electrochemical Methods, 2nd ed., 2001, "
                "ch. 3); trend as paper Figs. 4-6 (R falls as current rises)",
                "r0 magnitude": "2-3 mOhm DC resistance at 25 C, typical of 20 Ah LFP "
                "prismatic cells; representative, not a measured cell",
                "activation energies": "Arrhenius scaling, Ea = 20 kJ/mol for R0 (order of "
                "electrolyte conductivity, Valoen & Reimers 2005, J. Electrochem. Soc. 152 "
                "A882), 40 kJ/mol (R1, charge transfer, order reported by Jow et al. 2018, "
                "J. Electrochem. Soc. 165 A361) and 30 kJ/mol (R2, diffusion); resistances "
                "rise as temperature falls (paper Figs. 4-6)",
                "soc dependence": "resistances rise towards low SOC (paper section 2.1)",
                "time constants": "tau1 = 15 s, tau2 = 300 s, typical 2-RC fits of LFP "
                "HPPC pulses and relaxations",
                "ocv": "LFP/graphite shape: flat plateau 3.25-3.34 V, steep below 10 % and "
                "above 95 % SOC; OCV(T) = OCV(25 C) + dOCV/dT (T - 25 C), so the table "
                "and the entropic coefficient agree",
                "docv_dt_v_per_k": "-0.02 to -0.40 mV/K, within the range measured on "
                "LFP/graphite cells (Forgez et al. 2010, J. Power Sources 195 2961; "
                "Viswanathan et al. 2010, J. Power Sources 195 3720)",
            },
            "provenance": {
                "command": "python tools/make_lfp_20ah.py",
                "date": dt.date.today().isoformat(),
                "data": "none (literature forms above)",
            },
        },
    )


if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "deploy" / "cells" / "lfp-20ah-representative.yaml"
    save_cell_parameters(build(), out)
    print(f"wrote {out}")
