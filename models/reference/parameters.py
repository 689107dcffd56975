"""The physics reference cell's parameter set: PyBaMM's Prada2013 LFP, scaled to Table 1.

Data with sources, kept apart from the runners (`dfn`) as PyBaMM keeps its parameter sets
apart from its models. PyBaMM is imported inside the functions, so `packtherm.models`
imports without the `reference` extra.

* Base: PyBaMM's ``Prada2013`` (Prada et al., J. Electrochem. Soc. 160 (2013) A616), with
  its stock OCPs (LFP: Afshar 2017; graphite: Chen 2020) and exchange-current densities
  (LFP: Kashkooli 2017, E_a = 39.57 kJ/mol; graphite: Chen 2020, E_a = 35 kJ/mol; both
  already Arrhenius in PyBaMM's set, kept as they are).
* 20 Ah (paper Table 1): the electrode width is scaled so that the capacity between the
  OCV limits 3.65 V (SOC 1) and 2.5 V (SOC 0), Table 1's cut-offs, is 20.000 Ah
  (0.18 m2 -> 1.60 m2 of electrode; the stack thickness is Prada's).
* Graphite diffusivity 3.3e-14 m2/s (Chen et al., J. Electrochem. Soc. 167 (2020) 080534,
  the graphite whose OCP Prada2013 already borrows) instead of Prada's 3e-15, which
  limits the 5 um graphite particles (R^2/D = 2.3 h) so that 1C delivered only ~84 %.
* Arrhenius temperature dependence, D(T) = D_ref exp(E_a/R (1/T_ref - 1/T)), T_ref = 298.15 K,
  with the activation energies of the About:Energy LFP|graphite 18650 parameterisation
  (BPX example ``lfp_18650_cell_BPX.json``, FaradayInstitution/BPX, 2022): graphite
  diffusivity 30 kJ/mol, LFP diffusivity 80 kJ/mol, electrolyte conductivity and
  diffusivity 17.1 kJ/mol (the latter two as in Ecker et al., J. Electrochem. Soc. 162
  (2015) A1836, and Nyman et al. 2008).
* Entropic coefficients dU/dT: graphite, the fit of O'Regan et al., Electrochim. Acta 425
  (2022) 140700; LFP, the data of Gerver and Meyers, J. Electrochem. Soc. 158 (2011) A835,
  both as tabulated in the same BPX file. The OCPs become U(x, T) = U_ref(x) +
  (T - T_ref) dU/dT(x), so the OCV, and the reversible heat, depend on temperature.
* Thermal: PyBaMM's lumped model with a lumped heat capacity: total m c = 0.654 kg x
  1060 J/(kg K) = 693.2 J/K (Table 1) over the 148 x 27 x 98 mm cell, and cooling hA in
  W/K towards the ambient (0 = insulated).
* Current collectors (12 um Cu, 16 um Al; conductivities), which Prada2013 lacks: Chen 2020.

Other parameterisations of the same chemistry (`physics`: factors on the diffusivities,
exchange currents, electrolyte transport, entropic coefficients and heat capacity) are
selected by name (`physics=`); `base` is this set unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cell.datasheet import TABLE1_CELL
from ..units import FARADAY_C_PER_MOL, KELVIN, T_REF_K, arrhenius_factor
from .physics import BASE, Physics, physics_named
from .pybamm_api import update_parameters

CELL = TABLE1_CELL
CAPACITY_AH = CELL.capacity_ah
VOLTAGE_MIN_V = CELL.voltage_min_v
VOLTAGE_MAX_V = CELL.voltage_max_v
EVENT_VOLTAGE_V = (2.0, 4.0)  # solver limits of profile runs, wider than the cut-offs

E_A_GRAPHITE_DIFFUSIVITY = 30_000.0  # J/mol, BPX LFP 18650 example
E_A_LFP_DIFFUSIVITY = 80_000.0  # J/mol, BPX LFP 18650 example
E_A_ELECTROLYTE = 17_100.0  # J/mol, conductivity and diffusivity, BPX / Ecker 2015
D_GRAPHITE_M2_S = 3.3e-14  # Chen 2020
D_LFP_M2_S = 5.9e-18  # Prada 2013 (stock)
D_ELECTROLYTE_M2_S = 2e-10  # Prada 2013 (stock)

# Gerver & Meyers 2011 LFP entropic coefficient [V/K] vs LFP stoichiometry (BPX table).
LFP_DUDT_STO = np.linspace(0.0, 1.0, 21)
LFP_DUDT_V_PER_K = np.array([
    1.0e-4, 4.7145e-05, 3.7666e-05, 2.0299e-05, 5.9833e-06, -4.6859e-06, -1.3966e-05,
    -2.3528e-05, -3.3593e-05, -4.3433e-05, -5.2311e-05, -6.0211e-05, -6.8006e-05,
    -7.6939e-05, -8.7641e-05, -9.913e-05, -0.00010855, -0.00011266, -0.00011238,
    -0.00010921, -0.00022539,
])  # fmt: skip

# Bump when the parameter set or the way runs are made changes: it keys the file cache.
PARAMETER_VERSION = "2"


def _arrhenius(e_a: float, temp_k: Any) -> Any:
    import pybamm

    return arrhenius_factor(e_a, temp_k, T_REF_K, exp=pybamm.exp)


def graphite_diffusivity(sto: Any, temp_k: Any) -> Any:
    """Chen 2020 graphite diffusivity with a 30 kJ/mol activation energy [m2/s]."""
    return D_GRAPHITE_M2_S * _arrhenius(E_A_GRAPHITE_DIFFUSIVITY, temp_k)


def lfp_diffusivity(sto: Any, temp_k: Any) -> Any:
    """Prada 2013 LFP diffusivity with an 80 kJ/mol activation energy [m2/s]."""
    return D_LFP_M2_S * _arrhenius(E_A_LFP_DIFFUSIVITY, temp_k)


def electrolyte_diffusivity(c_e: Any, temp_k: Any) -> Any:
    """Prada 2013 electrolyte diffusivity with a 17.1 kJ/mol activation energy [m2/s]."""
    return D_ELECTROLYTE_M2_S * _arrhenius(E_A_ELECTROLYTE, temp_k)


def electrolyte_conductivity(c_e: Any, temp_k: Any) -> Any:
    """Prada 2013 conductivity (LiPF6 in EC:EMC 3:7) times a 17.1 kJ/mol Arrhenius [S/m]."""
    from pybamm.input.parameters.lithium_ion.Prada2013 import (
        electrolyte_conductivity_Prada2013,
    )

    return electrolyte_conductivity_Prada2013(c_e, temp_k) * _arrhenius(E_A_ELECTROLYTE, temp_k)


def graphite_entropic_v_per_k(sto: Any) -> Any:
    """O'Regan 2022 graphite dU/dT fit [V/K] (works on numpy arrays and PyBaMM symbols)."""
    import pybamm

    exp = pybamm.exp if isinstance(sto, pybamm.Symbol) else np.exp
    return (-0.1112 * sto + 0.02914 + 0.3561 * exp(-((sto - 0.08309) ** 2) / 0.004616)) / 1000.0


def lfp_entropic_v_per_k(sto: Any) -> Any:
    """Gerver & Meyers 2011 LFP dU/dT [V/K], linear in the tabulated stoichiometry."""
    import pybamm

    if isinstance(sto, pybamm.Symbol):
        return pybamm.Interpolant(LFP_DUDT_STO, LFP_DUDT_V_PER_K, sto, interpolator="linear")
    return np.interp(sto, LFP_DUDT_STO, LFP_DUDT_V_PER_K)


def _prada_capacity_ah(pv: Any) -> float:
    """Capacity between the OCV limits of SOC 0 and 1 (from the eSOH stoichiometries)."""
    full = pv.set_initial_state(1.0, inplace=False)
    empty = pv.set_initial_state(0.0, inplace=False)
    key = "Initial concentration in positive electrode [mol.m-3]"
    area = pv["Electrode height [m]"] * pv["Electrode width [m]"]
    volume = (
        area
        * pv["Positive electrode thickness [m]"]
        * pv["Positive electrode active material volume fraction"]
    )
    return float(volume * FARADAY_C_PER_MOL * (empty[key] - full[key]) / 3600.0)


def _scaled(function: Any, factor: float) -> Any:
    """`function` times `factor` (the function itself when the factor is 1)."""
    if factor == 1.0:
        return function

    def scaled(*args: Any) -> Any:
        return factor * function(*args)

    return scaled


def parameter_values(
    ambient_c: float = 25.0,
    cooling_w_per_k: float = 0.0,
    initial_temp_c: float | None = None,
    event_voltage_v: tuple[float, float] = EVENT_VOLTAGE_V,
    physics: str | Physics = BASE,
) -> Any:
    """The reference cell's PyBaMM ParameterValues (see the module docstring), of the
    named parameterisation (`physics.PHYSICS`; `base` is this module's set)."""
    import pybamm

    if cooling_w_per_k < 0 or not math.isfinite(cooling_w_per_k):
        raise ValueError(f"cooling_w_per_k must be finite and >= 0, got {cooling_w_per_k!r}")
    ph = physics_named(physics)
    pv = pybamm.ParameterValues("Prada2013")
    j0_n = pv["Negative electrode exchange-current density [A.m-2]"]
    j0_p = pv["Positive electrode exchange-current density [A.m-2]"]
    update_parameters(
        pv,
        {
            "Open-circuit voltage at 0% SOC [V]": VOLTAGE_MIN_V,
            "Open-circuit voltage at 100% SOC [V]": VOLTAGE_MAX_V,
            "Negative particle diffusivity [m2.s-1]": _scaled(
                graphite_diffusivity, ph.graphite_diffusivity
            ),
            "Positive particle diffusivity [m2.s-1]": _scaled(lfp_diffusivity, ph.lfp_diffusivity),
            "Electrolyte diffusivity [m2.s-1]": _scaled(
                electrolyte_diffusivity, ph.electrolyte_transport
            ),
            "Electrolyte conductivity [S.m-1]": _scaled(
                electrolyte_conductivity, ph.electrolyte_transport
            ),
            "Negative electrode exchange-current density [A.m-2]": _scaled(
                j0_n, ph.graphite_exchange_current
            ),
            "Positive electrode exchange-current density [A.m-2]": _scaled(
                j0_p, ph.lfp_exchange_current
            ),
            "Negative electrode OCP entropic change [V.K-1]": _scaled(
                graphite_entropic_v_per_k, ph.entropic
            ),
            "Positive electrode OCP entropic change [V.K-1]": _scaled(
                lfp_entropic_v_per_k, ph.entropic
            ),
            "Reference temperature [K]": T_REF_K,
        },
        new_keys=False,
    )
    update_parameters(
        pv,
        {
            "Negative current collector thickness [m]": 1.2e-5,
            "Positive current collector thickness [m]": 1.6e-5,
            "Negative current collector conductivity [S.m-1]": 58411000.0,
            "Positive current collector conductivity [S.m-1]": 36914000.0,
            "Cell volume [m3]": CELL.volume_m3,
            "Cell cooling surface area [m2]": CELL.surface_m2,
            "Cell heat capacity [J.K-1.m-3]": thermal_mass_j_per_k(ph) / CELL.volume_m3,
            "Total heat transfer coefficient [W.m-2.K-1]": cooling_w_per_k / CELL.surface_m2,
        },
        new_keys=True,
    )
    scale = CAPACITY_AH / _prada_capacity_ah(pv)
    update_parameters(
        pv,
        {
            "Electrode width [m]": pv["Electrode width [m]"] * scale,
            "Nominal cell capacity [A.h]": CAPACITY_AH,
            "Current function [A]": CAPACITY_AH,
            "Lower voltage cut-off [V]": event_voltage_v[0],
            "Upper voltage cut-off [V]": event_voltage_v[1],
            "Ambient temperature [K]": ambient_c + KELVIN,
            "Initial temperature [K]": (ambient_c if initial_temp_c is None else initial_temp_c)
            + KELVIN,
        },
        new_keys=False,
    )
    return pv


def thermal_mass_j_per_k(physics: str | Physics = BASE) -> float:
    """The physics cell's lumped m c [J/K]: Table 1's, times the parameterisation's factor."""
    return CELL.thermal_mass_j_per_k * physics_named(physics).heat_capacity


def electrode_area_m2(physics: str | Physics = BASE) -> float:
    pv = parameter_values(physics=physics)
    return float(pv["Electrode height [m]"] * pv["Electrode width [m]"])


def soc_stoichiometries(
    soc: NDArray[np.float64], physics: str | Physics = BASE
) -> tuple[NDArray, NDArray]:
    """(graphite x_n, LFP x_p) at rest for each SOC (linear between the eSOH limits)."""
    pv = parameter_values(physics=physics)
    full = pv.set_initial_state(1.0, inplace=False)
    empty = pv.set_initial_state(0.0, inplace=False)
    cn = "Initial concentration in negative electrode [mol.m-3]"
    cp = "Initial concentration in positive electrode [mol.m-3]"
    cn_max = pv["Maximum concentration in negative electrode [mol.m-3]"]
    cp_max = pv["Maximum concentration in positive electrode [mol.m-3]"]
    soc = np.asarray(soc, dtype=float)
    xn = (empty[cn] + soc * (full[cn] - empty[cn])) / cn_max
    xp = (empty[cp] + soc * (full[cp] - empty[cp])) / cp_max
    return xn, xp


def entropic_coefficient_v_per_k(
    soc: NDArray[np.float64], physics: str | Physics = BASE
) -> NDArray[np.float64]:
    """Cell dOCV/dT [V/K] at rest vs SOC: dU_p/dT(x_p) - dU_n/dT(x_n)."""
    ph = physics_named(physics)
    xn, xp = soc_stoichiometries(soc, ph)
    dudt = lfp_entropic_v_per_k(xp) - graphite_entropic_v_per_k(xn)
    return np.asarray(ph.entropic * dudt, dtype=float)
