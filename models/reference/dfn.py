"""Independent physics reference cell: PyBaMM's DFN on the parameter set of `parameters`.

packtherm's accuracy figures are measured against this cell, which shares no equations
with the TECM: a porous-electrode (Doyle-Fuller-Newman) model solved by PyBaMM, with a
lumped thermal model. PyBaMM is imported inside the functions, so `packtherm.models`
imports without the `reference` extra.

Voltage events are widened to 2.0-4.0 V for profile runs, so that an HPPC charge pulse
or a drive that briefly crosses Table 1's cut-offs is simulated rather than truncated;
`packtherm reference hppc|drive` report how many samples leave 2.5-3.65 V.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..protocols.hppc_log import HppcLog
from ..units import KELVIN
from .parameters import CAPACITY_AH, VOLTAGE_MIN_V, parameter_values
from .physics import BASE, Physics

MODEL_KINDS = ("DFN", "SPMe")
DEFAULT_MODEL = "DFN"
RTOL, ATOL = 1e-6, 1e-6
# Every option whose default has changed between the PyBaMM releases packtherm supports is
# set here, so the physics does not move with the installed release: 26.12 turned the heat
# of mixing on by default (this cell's heat is Bernardi's, without it).
MODEL_OPTIONS = {
    "thermal": "lumped",
    "use lumped thermal capacity": "true",
    "heat of mixing": "false",
}
STOPS = ("samples", "steps")  # where the solver stops: every sample, or the current's steps


def make_model(kind: str = DEFAULT_MODEL) -> Any:
    """PyBaMM DFN or SPMe with the lumped thermal model and lumped heat capacity."""
    import pybamm

    if kind not in MODEL_KINDS:
        raise ValueError(f"model kind must be one of {MODEL_KINDS}, got {kind!r}")
    return getattr(pybamm.lithium_ion, kind)(dict(MODEL_OPTIONS))


def make_simulation(kind: str, pv: Any, **kwargs: Any) -> Any:
    """A PyBaMM Simulation on the reference mesh: 20 points across each layer, 30 in each
    particle, refined towards the particle surface (exponential, stretch 3), with finite
    volumes in the particles as well as across the layers (set here: PyBaMM 26.12 made a
    6-point polynomial Galerkin method the particles' default).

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
    methods = dict(model.default_spatial_methods)
    for particle in ("negative particle", "positive particle"):
        submesh[particle] = surface
        methods[particle] = pybamm.FiniteVolume()
    var_pts = {"x_n": 20, "x_s": 20, "x_p": 20, "r_n": 30, "r_p": 30}
    return pybamm.Simulation(
        model,
        parameter_values=pv,
        var_pts=var_pts,
        submesh_types=submesh,
        spatial_methods=methods,
        **kwargs,
    )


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

    def hppc_log(self, name: str) -> HppcLog:
        """The run as an HPPC log (the HPPC CSV's columns)."""
        return HppcLog(name, self.time_s, self.current_a, self.voltage_v, self.temp_c,
                       self.ambient_c, 100.0 * self.soc)  # fmt: skip


def run_profile(
    time_s: NDArray[np.float64],
    current_a: NDArray[np.float64],
    ambient_c: float | NDArray[np.float64],
    cooling_w_per_k: float = 0.0,
    initial_soc: float = 1.0,
    initial_temp_c: float | None = None,
    kind: str = DEFAULT_MODEL,
    stops: str = "samples",
    physics: str | Physics = BASE,
) -> ReferenceRun:
    """Run the physics cell (of the named parameterisation, `physics`) on a sampled current
    profile, linear between samples.

    With `stops="samples"` every sample time is a solver stop point (IDAKLU treats t_eval
    as discontinuities), so a current step given as two samples 1 ms apart is resolved
    exactly instead of being stepped over. `stops="steps"` stops only at the samples
    where the current changes (the first and last too) and interpolates the solution at
    the others (IDAKLU's t_interp): the same steps are resolved, a 10 Hz log solves ~30x
    faster, and the voltage is within 0.002 mV of every-sample stops (1 h of HPPC pulses
    at 10 Hz). Ambient may be a scalar or a per-sample array (degC). Raises ValueError on
    bad arrays, RuntimeError if the cell leaves its physical range.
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
    if stops not in STOPS:
        raise ValueError(f"stops must be one of {STOPS}, got {stops!r}")
    tr = t - t[0]
    at = np.ones(t.shape, dtype=bool)
    if stops == "steps":
        # between two changes the current is constant: those knots are the whole profile
        # (a current interpolant on every 10 Hz sample made the solve ~20x slower)
        changes = np.diff(i) != 0
        at[1:-1] = changes[1:] | changes[:-1]
    amb = np.broadcast_to(np.asarray(ambient_c, dtype=float), t.shape).astype(float)
    pv = parameter_values(float(amb[0]), cooling_w_per_k, initial_temp_c, physics=physics)
    pv["Current function [A]"] = pybamm.Interpolant(tr[at], i[at], pybamm.t, interpolator="linear")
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
        sol = sim.solve(t_eval=tr[at], t_interp=tr, initial_soc=initial_soc)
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
    stops: str = "samples",
    physics: str | Physics = BASE,
) -> ReferenceRun:
    """An HPPC protocol (`packtherm.models.protocols.hppc`, default packtherm's own) on the
    physics cell.

    From a rested cell at the protocol's start SOC (just below full charge, SOC 1 = OCV
    3.65 V, or the full cell itself) at the ambient temperature, sampled at the protocol's
    logging period with every current step kept sharp (two samples 1 ms apart, both stop
    points; `stops` as in `run_profile`).
    """
    from ..protocols.hppc import HppcProtocol

    proto = HppcProtocol() if protocol is None else protocol
    time_s, current_a, _ = proto.sample(CAPACITY_AH)
    return run_profile(
        time_s, current_a, ambient_c, cooling_w_per_k, proto.start_soc, None, kind, stops, physics
    )


def run_ocv_test(
    ambient_c: float,
    cooling_w_per_k: float = 0.0,
    kind: str = DEFAULT_MODEL,
    protocol: Any = None,
    dt_s: float = 60.0,
    physics: str | Physics = BASE,
) -> ReferenceRun:
    """The low-rate pseudo-OCV test (`protocols.low_rate_ocv`) on the physics cell, from a
    rested full charge at the ambient temperature, sampled every `dt_s` with sharp steps."""
    from ..protocols.low_rate_ocv import OcvTestProtocol
    from ..protocols.schedule import sample_schedule

    proto = OcvTestProtocol() if protocol is None else protocol
    time_s, current_a, _ = sample_schedule(proto.segments(CAPACITY_AH), dt_s)
    return run_profile(
        time_s, current_a, ambient_c, cooling_w_per_k, 1.0, None, kind, physics=physics
    )


def capacity_test_ah(
    c_rate: float,
    ambient_c: float = 25.0,
    cooling_w_per_k: float = 10.0,
    kind: str = DEFAULT_MODEL,
    physics: str | Physics = BASE,
) -> tuple[float, float]:
    """(capacity Ah, energy Wh) of a constant-current discharge from SOC 1 to 2.5 V."""
    import pybamm

    pv = parameter_values(
        ambient_c, cooling_w_per_k, event_voltage_v=(VOLTAGE_MIN_V, 4.0), physics=physics
    )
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
    physics: str | Physics = BASE,
) -> tuple[float, float]:
    """(R at 1 ms, R at `pulse_s`) of a pulse from rest: (OCV - V(t)) / I, isothermal."""
    t = np.concatenate([[0.0], [1e-3], np.arange(1.0, pulse_s + 0.5, 1.0)])
    i = np.full(t.shape, float(current_a))
    i[0] = 0.0
    run = run_profile(t, i, temp_c, 1e3, soc, None, kind, physics=physics)
    ocv = run.voltage_v[0]
    return float((ocv - run.voltage_v[1]) / current_a), float((ocv - run.voltage_v[-1]) / current_a)
