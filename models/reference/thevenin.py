"""PyBaMM's Thevenin 2-RC model set up to describe exactly packtherm's TECM physics.

An independent implementation (a DAE solved by IDAKLU) against which the TECM is checked
(tests) and timed (bench). Needs the `reference` extra; pybamm is imported lazily.

Mapping, so both solve the same physics:
- current: PyBaMM's is discharge-positive like ours; the sampled profile is a linear
  interpolant, i.e. the TECM's first-order hold.
- RC heat: PyBaMM's stock RC element heats with the terminal current (-I * v_rc); the TECM
  uses the resistor's own dissipation U^2/R (the difference is the energy stored in the
  capacitor, d/dt of C U^2 / 2). The RC element here is subclassed to dissipate U^2/R.
- thermal: PyBaMM couples cell -> jig -> air. The cell-jig coefficient is our hA and the
  jig gets a huge thermal mass, so it stays at its initial temperature: it is the
  ambient/coolant of the TECM (so the ambient must equal the initial temperature).
- parameters: constant R, C (the TECM's tables are then constant too), OCV(SOC) and a
  constant entropic coefficient; reversible heat -I T dU/dT in both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .pybamm_api import update_parameters

HUGE_JIG_THERMAL_MASS_J_PER_K = 1e12


def _dissipative_rc_element() -> type:
    """PyBaMM's RC element with Q_irr = U^2 / R (the resistor's dissipation)."""
    from pybamm.models.submodels.equivalent_circuit_elements.rc_element import RCElement

    class DissipativeRCElement(RCElement):  # type: ignore[misc, valid-type]
        def get_coupled_variables(self, variables):
            variables = super().get_coupled_variables(variables)
            n = self.element_number
            vrc = variables[f"Element-{n} overpotential [V]"]
            r = variables[f"R{n} [Ohm]"]
            variables[f"Element-{n} irreversible heat generation [W]"] = vrc**2 / r
            return variables

    return DissipativeRCElement


def build_thevenin(
    time_s: NDArray[np.float64],
    current_a: NDArray[np.float64],
    *,
    r0_ohm: float,
    r1_ohm: float,
    c1_f: float,
    r2_ohm: float,
    c2_f: float,
    ocv_v: Callable[[Any], Any],
    docv_dt_v_per_k: float,
    capacity_ah: float,
    thermal_mass_j_per_k: float,
    cooling_w_per_k: float,
    initial_soc: float,
    initial_temp_k: float,
    voltage_limits_v: tuple[float, float] = (0.0, 10.0),
    rtol: float = 1e-9,
    atol: float = 1e-10,
):
    """Return a ready pybamm.Simulation of the 2-RC Thevenin model on this profile.

    The default tolerances are tight for comparisons; PyBaMM's own defaults are
    rtol=1e-4, atol=1e-6.
    """
    import pybamm

    model = pybamm.equivalent_circuit.Thevenin(options={"number of rc elements": 2}, build=False)
    rc = _dissipative_rc_element()
    for n in (1, 2):
        key = f"Element-{n} (RC)"
        if key not in model.submodels:
            raise RuntimeError(f"unexpected PyBaMM Thevenin submodels: {list(model.submodels)}")
        model.submodels[key] = rc(model.param, n, model.options)
    model.build_model()

    values = pybamm.ParameterValues("ECM_Example")
    current = pybamm.Interpolant(np.asarray(time_s), np.asarray(current_a), pybamm.t)
    update_parameters(
        values,
        {
            "Cell capacity [A.h]": capacity_ah,
            "Nominal cell capacity [A.h]": capacity_ah,
            "Current function [A]": current,
            "Initial SoC": initial_soc,
            "Initial temperature [K]": initial_temp_k,
            "Ambient temperature [K]": initial_temp_k,
            "Cell thermal mass [J/K]": thermal_mass_j_per_k,
            "Cell-jig heat transfer coefficient [W/K]": cooling_w_per_k,
            "Jig thermal mass [J/K]": HUGE_JIG_THERMAL_MASS_J_PER_K,
            "Jig-air heat transfer coefficient [W/K]": 0.0,
            "Open-circuit voltage [V]": ocv_v,
            "R0 [Ohm]": r0_ohm,
            "R1 [Ohm]": r1_ohm,
            "C1 [F]": c1_f,
            "R2 [Ohm]": r2_ohm,
            "C2 [F]": c2_f,
            "Element-1 initial overpotential [V]": 0.0,
            "Element-2 initial overpotential [V]": 0.0,
            "Entropic change [V/K]": docv_dt_v_per_k,
            "Lower voltage cut-off [V]": voltage_limits_v[0],
            "Upper voltage cut-off [V]": voltage_limits_v[1],
        },
        new_keys=True,
    )
    solver = pybamm.IDAKLUSolver(rtol=rtol, atol=atol)
    return pybamm.Simulation(model, parameter_values=values, solver=solver)


def solve_thevenin(sim, time_s: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Solve at the profile's sample times; voltage (V) and cell temperature (K)."""
    t = np.asarray(time_s)
    sol = sim.solve(t_eval=[t[0], t[-1]], t_interp=t)
    return {
        "voltage_v": sol["Voltage [V]"].entries,
        "temp_k": sol["Cell temperature [degC]"].entries + 273.15,
        "soc": sol["SoC"].entries,
    }
