"""Independent physics reference cell: PyBaMM's DFN with Prada2013 LFP, scaled to Table 1.

packtherm's accuracy figures are measured against this cell, which shares no equations
with the TECM: a porous-electrode (Doyle-Fuller-Newman) model solved by PyBaMM, with a
lumped thermal model. PyBaMM is imported inside the functions, so `packtherm.models`
imports without the `reference` extra.

Parameter set (data with sources, after PyBaMM's convention):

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

Voltage events are widened to 2.0-4.0 V for profile runs, so that an HPPC charge pulse
or a drive that briefly crosses Table 1's cut-offs is simulated rather than truncated;
`packtherm reference hppc|drive` report how many samples leave 2.5-3.65 V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

CAPACITY_AH = 20.0
VOLTAGE_MIN_V = 2.5
VOLTAGE_MAX_V = 3.65
CELL_MASS_KG = 0.654
SPECIFIC_HEAT_J_PER_KGK = 1060.0
CELL_SIZE_M = (0.148, 0.027, 0.098)
T_REF_K = 298.15
KELVIN = 273.15
EVENT_VOLTAGE_V = (2.0, 4.0)  # solver limits of profile runs, wider than the cut-offs

GAS_CONSTANT = 8.314462618
FARADAY = 96485.33212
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
MODEL_KINDS = ("DFN", "SPMe")
DEFAULT_MODEL = "DFN"
RTOL, ATOL = 1e-6, 1e-6


def thermal_mass_j_per_k() -> float:
    return CELL_MASS_KG * SPECIFIC_HEAT_J_PER_KGK


def cell_volume_m3() -> float:
    a, b, c = CELL_SIZE_M
    return a * b * c


def cell_surface_m2() -> float:
    a, b, c = CELL_SIZE_M
    return 2.0 * (a * b + a * c + b * c)


def _arrhenius(e_a: float, temp_k: Any) -> Any:
    import pybamm

    return pybamm.exp(e_a / GAS_CONSTANT * (1.0 / T_REF_K - 1.0 / temp_k))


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
    return float(volume * FARADAY * (empty[key] - full[key]) / 3600.0)


def parameter_values(
    ambient_c: float = 25.0,
    cooling_w_per_k: float = 0.0,
    initial_temp_c: float | None = None,
    event_voltage_v: tuple[float, float] = EVENT_VOLTAGE_V,
) -> Any:
    """The reference cell's PyBaMM ParameterValues (see the module docstring)."""
    import pybamm

    if cooling_w_per_k < 0 or not math.isfinite(cooling_w_per_k):
        raise ValueError(f"cooling_w_per_k must be finite and >= 0, got {cooling_w_per_k!r}")
    pv = pybamm.ParameterValues("Prada2013")
    pv.update(
        {
            "Open-circuit voltage at 0% SOC [V]": VOLTAGE_MIN_V,
            "Open-circuit voltage at 100% SOC [V]": VOLTAGE_MAX_V,
            "Negative particle diffusivity [m2.s-1]": graphite_diffusivity,
            "Positive particle diffusivity [m2.s-1]": lfp_diffusivity,
            "Electrolyte diffusivity [m2.s-1]": electrolyte_diffusivity,
            "Electrolyte conductivity [S.m-1]": electrolyte_conductivity,
            "Negative electrode OCP entropic change [V.K-1]": graphite_entropic_v_per_k,
            "Positive electrode OCP entropic change [V.K-1]": lfp_entropic_v_per_k,
            "Reference temperature [K]": T_REF_K,
        }
    )
    pv.update(
        {
            "Negative current collector thickness [m]": 1.2e-5,
            "Positive current collector thickness [m]": 1.6e-5,
            "Negative current collector conductivity [S.m-1]": 58411000.0,
            "Positive current collector conductivity [S.m-1]": 36914000.0,
            "Cell volume [m3]": cell_volume_m3(),
            "Cell cooling surface area [m2]": cell_surface_m2(),
            "Cell heat capacity [J.K-1.m-3]": thermal_mass_j_per_k() / cell_volume_m3(),
            "Total heat transfer coefficient [W.m-2.K-1]": cooling_w_per_k / cell_surface_m2(),
        },
        check_already_exists=False,
    )
    scale = CAPACITY_AH / _prada_capacity_ah(pv)
    pv.update(
        {
            "Electrode width [m]": pv["Electrode width [m]"] * scale,
            "Nominal cell capacity [A.h]": CAPACITY_AH,
            "Current function [A]": CAPACITY_AH,
            "Lower voltage cut-off [V]": event_voltage_v[0],
            "Upper voltage cut-off [V]": event_voltage_v[1],
            "Ambient temperature [K]": ambient_c + KELVIN,
            "Initial temperature [K]": (ambient_c if initial_temp_c is None else initial_temp_c)
            + KELVIN,
        }
    )
    return pv


def make_model(kind: str = DEFAULT_MODEL) -> Any:
    """PyBaMM DFN or SPMe with the lumped thermal model and lumped heat capacity."""
    import pybamm

    if kind not in MODEL_KINDS:
        raise ValueError(f"model kind must be one of {MODEL_KINDS}, got {kind!r}")
    options = {"thermal": "lumped", "use lumped thermal capacity": "true"}
    return getattr(pybamm.lithium_ion, kind)(options)


def make_simulation(kind: str, pv: Any, **kwargs: Any) -> Any:
    """A PyBaMM Simulation on the reference mesh: 20 points across each layer, 30 in each
    particle, refined towards the particle surface (exponential, stretch 3).

    On a 3C pulse at SOC 0.1-0.15 and 15 degC (graphite nearly empty, the steepest case)
    this is within 0.12 mV of a 200-point uniform graphite-particle mesh; PyBaMM's default
    20-point uniform particle mesh is 6 mV off there.
    """
    import pybamm

    model = make_model(kind)
    surface = pybamm.MeshGenerator(
        pybamm.Exponential1DSubMesh, submesh_params={"side": "right", "stretch": 3.0}
    )
    submesh = dict(model.default_submesh_types)
    submesh["negative particle"] = surface
    submesh["positive particle"] = surface
    var_pts = {"x_n": 20, "x_s": 20, "x_p": 20, "r_n": 30, "r_p": 30}
    return pybamm.Simulation(
        model, parameter_values=pv, var_pts=var_pts, submesh_types=submesh, **kwargs
    )


def electrode_area_m2() -> float:
    pv = parameter_values()
    return float(pv["Electrode height [m]"] * pv["Electrode width [m]"])


def soc_stoichiometries(soc: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """(graphite x_n, LFP x_p) at rest for each SOC (linear between the eSOH limits)."""
    pv = parameter_values()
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


def entropic_coefficient_v_per_k(soc: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cell dOCV/dT [V/K] at rest vs SOC: dU_p/dT(x_p) - dU_n/dT(x_n)."""
    xn, xp = soc_stoichiometries(soc)
    return np.asarray(lfp_entropic_v_per_k(xp) - graphite_entropic_v_per_k(xn), dtype=float)


@dataclass(frozen=True)
class ReferenceRun:
    """A physics-cell trajectory at the requested sample times (cell level, SI + degC)."""

    time_s: NDArray[np.float64]
    current_a: NDArray[np.float64]  # discharge positive, as PyBaMM applied it
    voltage_v: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    ambient_c: NDArray[np.float64]
    soc: NDArray[np.float64]  # initial SOC - discharged charge / CAPACITY_AH
    discharge_ah: NDArray[np.float64]  # PyBaMM's integrated discharge capacity
    heat_w: NDArray[np.float64]  # total heat generation (irreversible + reversible)
    model: str


def run_profile(
    time_s: NDArray[np.float64],
    current_a: NDArray[np.float64],
    ambient_c: float | NDArray[np.float64],
    cooling_w_per_k: float = 0.0,
    initial_soc: float = 1.0,
    initial_temp_c: float | None = None,
    kind: str = DEFAULT_MODEL,
) -> ReferenceRun:
    """Run the physics cell on a sampled current profile, linear between samples.

    Every sample time is a solver stop point (IDAKLU treats t_eval as discontinuities),
    so a current step given as two samples 1 ms apart is resolved exactly instead of
    being stepped over. Ambient may be a scalar or a per-sample array (degC). Raises
    ValueError on bad arrays, RuntimeError if the cell leaves its physical range.
    """
    import pybamm

    t = np.asarray(time_s, dtype=float)
    i = np.asarray(current_a, dtype=float)
    if t.ndim != 1 or t.size < 2 or i.shape != t.shape:
        raise ValueError("time_s and current_a must be 1-D arrays of the same length >= 2")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(i))):
        raise ValueError("time_s and current_a must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time_s must be strictly increasing")
    if not 0.0 <= initial_soc <= 1.0:
        raise ValueError(f"initial_soc must be in [0, 1], got {initial_soc!r}")
    tr = t - t[0]
    amb = np.broadcast_to(np.asarray(ambient_c, dtype=float), t.shape).astype(float)
    pv = parameter_values(float(amb[0]), cooling_w_per_k, initial_temp_c)
    pv["Current function [A]"] = pybamm.Interpolant(tr, i, pybamm.t, interpolator="linear")
    if np.ptp(amb) > 0:
        amb_k = amb + KELVIN
        pv["Ambient temperature [K]"] = lambda y, z, tt: pybamm.Interpolant(
            tr, amb_k, tt, interpolator="linear"
        )
    outputs = [
        "Current [A]",
        "Voltage [V]",
        "Volume-averaged cell temperature [K]",
        "Discharge capacity [A.h]",
        "Total heating [W]",
    ]
    solver = pybamm.IDAKLUSolver(rtol=RTOL, atol=ATOL, output_variables=outputs)
    sim = make_simulation(kind, pv, solver=solver)
    try:
        sol = sim.solve(t_eval=tr, t_interp=tr, initial_soc=initial_soc)
    except pybamm.SolverError as exc:
        raise RuntimeError(f"PyBaMM's solver failed ({exc})") from None
    if sol.t[-1] < tr[-1] - 1e-9:
        raise RuntimeError(
            f"physics cell stopped at t = {sol.t[-1] + t[0]:.1f} s "
            f"({sol.termination}); the profile leaves the cell's range"
        )
    discharge = np.asarray(sol["Discharge capacity [A.h]"](tr))
    return ReferenceRun(
        time_s=t,
        current_a=np.asarray(sol["Current [A]"](tr)),
        voltage_v=np.asarray(sol["Voltage [V]"](tr)),
        temp_c=np.asarray(sol["Volume-averaged cell temperature [K]"](tr)) - KELVIN,
        ambient_c=amb,
        soc=initial_soc - discharge / CAPACITY_AH,
        discharge_ah=discharge,
        heat_w=np.asarray(sol["Total heating [W]"](tr)),
        model=kind,
    )


def run_hppc(
    ambient_c: float,
    cooling_w_per_k: float = 0.0,
    kind: str = DEFAULT_MODEL,
    protocol: Any = None,
) -> ReferenceRun:
    """The shared HPPC protocol (models/hppc_protocol.py) on the physics cell.

    From a rested cell at the protocol's start SOC (just below full charge, SOC 1 = OCV
    3.65 V) at the ambient temperature, sampled at 1 s with every current step kept sharp
    (two samples 1 ms apart, both stop points).
    """
    from ..protocols.hppc import HppcProtocol, sample_schedule

    proto = HppcProtocol() if protocol is None else protocol
    time_s, current_a, _ = sample_schedule(proto.segments(CAPACITY_AH))
    return run_profile(time_s, current_a, ambient_c, cooling_w_per_k, proto.start_soc, None, kind)


def run_ocv_test(
    ambient_c: float,
    cooling_w_per_k: float = 0.0,
    kind: str = DEFAULT_MODEL,
    protocol: Any = None,
    dt_s: float = 60.0,
) -> ReferenceRun:
    """The low-rate pseudo-OCV test (models/ocv_protocol.py) on the physics cell, from a
    rested full charge at the ambient temperature, sampled every `dt_s` with sharp steps."""
    from ..protocols.hppc import sample_schedule
    from ..protocols.ocv_test import OcvTestProtocol

    proto = OcvTestProtocol() if protocol is None else protocol
    time_s, current_a, _ = sample_schedule(proto.segments(CAPACITY_AH), dt_s)
    return run_profile(time_s, current_a, ambient_c, cooling_w_per_k, 1.0, None, kind)


def capacity_test_ah(
    c_rate: float,
    ambient_c: float = 25.0,
    cooling_w_per_k: float = 10.0,
    kind: str = DEFAULT_MODEL,
) -> tuple[float, float]:
    """(capacity Ah, energy Wh) of a constant-current discharge from SOC 1 to 2.5 V."""
    import pybamm

    pv = parameter_values(ambient_c, cooling_w_per_k, event_voltage_v=(VOLTAGE_MIN_V, 4.0))
    period = max(1.0, min(60.0, 360.0 / c_rate / 100.0))
    exp = pybamm.Experiment(
        [f"Discharge at {c_rate * CAPACITY_AH} A until {VOLTAGE_MIN_V} V"],
        period=f"{period} seconds",
    )
    sim = make_simulation(kind, pv, experiment=exp, solver=pybamm.IDAKLUSolver())
    sol = sim.solve(initial_soc=1.0)
    t = sol["Time [s]"].entries
    power = sol["Current [A]"].entries * sol["Voltage [V]"].entries
    energy_wh = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)) / 3600.0)
    return float(sol["Discharge capacity [A.h]"].entries[-1]), energy_wh


def pulse_resistance_ohm(
    current_a: float,
    temp_c: float,
    soc: float = 0.5,
    pulse_s: float = 10.0,
    kind: str = DEFAULT_MODEL,
) -> tuple[float, float]:
    """(R at 1 ms, R at `pulse_s`) of a pulse from rest: (OCV - V(t)) / I, isothermal."""
    t = np.concatenate([[0.0], [1e-3], np.arange(1.0, pulse_s + 0.5, 1.0)])
    i = np.full(t.shape, float(current_a))
    i[0] = 0.0
    run = run_profile(t, i, temp_c, 1e3, soc, None, kind)
    ocv = run.voltage_v[0]
    return float((ocv - run.voltage_v[1]) / current_a), float((ocv - run.voltage_v[-1]) / current_a)
