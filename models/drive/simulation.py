"""A drive end to end: driver + vehicle + TECM, recorded at 1 Hz.

Two passes, because the motion does not depend on the battery (the pack can always
deliver the motor's 200 kW; `pack_current_a` flags it if not):

1. Kinematics: driver (`SpeedController` on a planner's target) and longitudinal
   dynamics at 10 substeps per second (a PI driver and a 1 s Euler step would be too
   coarse for 2.7 m/s2 launches); per second the mean and mean square of the drive's
   electrical power, the pedal positions, and how much of the second was charging.
2. Electrics and heat at 1 Hz: pack current from power (eq. 20: traction + auxiliaries
   + thermal management, solved with the pack's internal resistance), or the charger's
   current at the terminus (constant current, tapered so no cell exceeds its maximum
   voltage, off at the charger's SOC limit); one `Tecm.step_pack` per second with the second's RMS current for the heat.

Sample k of the output is the state at t = k s; current_a is the mean over (k-1, k] and
accel_mps2 is (v_k - v_{k-1}) / 1 s, what a logger computing it from 1 Hz speed would see.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..cell.tecm import Tecm
from ..units import KELVIN, KMH_PER_MPS, accel_from_speed_mps2
from .cycles import bus_route, nedc
from .driver import DriverProfile, RoutePlanner, SpeedController, TracePlanner
from .vehicle import VehicleParameters, pack_current_a

SUBSTEPS = 10


class Planner(Protocol):
    @property
    def charging(self) -> bool: ...

    def target(self, t: float, s: float, v: float, dt: float) -> tuple[float, float]: ...

    def finished(self, t: float) -> bool: ...


@dataclass(frozen=True)
class Kinematics:
    """Pass 1 at 1 Hz (index k = time k s; per-second quantities cover (k-1, k])."""

    time_s: NDArray[np.float64]
    speed_kmh: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    accel_pedal_pct: NDArray[np.float64]
    brake_pedal_pct: NDArray[np.float64]
    position_m: NDArray[np.float64]
    drive_power_w: NDArray[np.float64]  # mean electrical power of the drive
    drive_power_sq_w2: NDArray[np.float64]  # mean square of it (for the RMS current)
    charging_share: NDArray[np.float64]  # share of the second spent charging


def drive_kinematics(
    vehicle: VehicleParameters,
    response_s: float,
    planner: Planner,
    max_duration_s: float = 6 * 3600.0,
    progress: Callable[[float], None] | None = None,
) -> Kinematics:
    """Drive the planner's target with the PI driver; stops when the planner is done."""
    ctrl = SpeedController(vehicle, response_s)
    dt = 1.0 / SUBSTEPS
    inertia = vehicle.inertia_kg()
    rec: dict[str, list[float]] = {k: [0.0] for k in Kinematics.__dataclass_fields__}
    t = s = v = 0.0
    sec = 0
    while not planner.finished(t) and t < max_duration_s:
        p_sum = p_sq = charge = 0.0
        for _ in range(SUBSTEPS):
            v_ref, a_ref = planner.target(t, s, v, dt)
            cmd = ctrl.command(v_ref, a_ref, v, dt)
            f_net = cmd.motor_force_n - cmd.friction_force_n - vehicle.road_load_n(v)
            v_new = max(0.0, v + f_net / inertia * dt)
            if v_ref <= 0.0 and v_new < 0.05:
                v_new = 0.0  # brake holds the bus at standstill
            v_mid = 0.5 * (v + v_new)
            p = vehicle.battery_traction_power_w(cmd.motor_force_n, v_mid)
            p_sum += p
            p_sq += p * p
            charge += planner.charging
            s += v_mid * dt
            v = v_new
            t += dt
        sec += 1
        t = float(sec)  # no drift from summing 0.1
        rec["time_s"].append(t)
        rec["speed_kmh"].append(v * KMH_PER_MPS)
        rec["accel_mps2"].append(
            accel_from_speed_mps2(rec["speed_kmh"][-1], rec["speed_kmh"][-2], 1.0)
        )
        rec["accel_pedal_pct"].append(cmd.accel_pedal_pct)
        rec["brake_pedal_pct"].append(cmd.brake_pedal_pct)
        rec["position_m"].append(s)
        rec["drive_power_w"].append(p_sum / SUBSTEPS)
        rec["drive_power_sq_w2"].append(p_sq / SUBSTEPS)
        rec["charging_share"].append(charge / SUBSTEPS)
        if progress is not None:
            progress(t)
    return Kinematics(**{k: np.asarray(x, dtype=float) for k, x in rec.items()})


@dataclass(frozen=True)
class DriveResult:
    table: dict[str, NDArray[np.float64]]  # drive-log columns + brake_pedal_pct, pack_heat_w
    charging: NDArray[np.bool_]
    distance_km: float
    drive_energy_kwh: float  # net pack energy while not charging (regen subtracted)
    power_limited_s: int  # seconds the pack could not deliver the requested power


def electrify(
    kin: Kinematics,
    vehicle: VehicleParameters,
    tecm: Tecm,
    soc: float,
    ambient_c: float,
    charge_c_rate: float = 2.0,
    charge_soc_max: float = 0.95,
) -> DriveResult:
    """Pass 2: pack current, voltage, SOC and temperature at 1 Hz with the TECM."""
    cell = tecm.cell
    ns, npar = tecm.pack.series, tecm.pack.parallel
    amb_k = ambient_c + KELVIN
    state = tecm.rest_state(soc, ambient_c)
    n = len(kin.time_s)
    out = {k: np.zeros(n) for k in ("current_a", "voltage_v", "soc_pct", "temp_c", "pack_heat_w")}
    out["voltage_v"][0] = ns * tecm.voltage(state)
    out["soc_pct"][0] = 100.0 * soc
    out["temp_c"][0] = ambient_c
    charging = kin.charging_share > 0
    cooled = tecm.cooling_w_per_k > 0
    energy_j = 0.0
    limited = 0
    i_prev = 0.0
    for k in range(1, n):
        temp_c = state.temp_k - KELVIN
        ocv = cell.ocv_at(state.soc, temp_c)
        r0 = cell.rc_at(state.soc, temp_c, abs(i_prev) / npar)[0][0]
        emf = ns * (ocv - state.u_rc1_v - state.u_rc2_v)
        r_pack = ns * r0 / npar
        removed_w = tecm.cooling_w_per_k * tecm.pack.cells * (temp_c - ambient_c)
        p_other = vehicle.aux_power_w + vehicle.btms_power_w(removed_w, cooled)
        p_mean = kin.drive_power_w[k] + p_other
        p_sq = kin.drive_power_sq_w2[k] + 2 * p_other * kin.drive_power_w[k] + p_other**2
        i_pack, was_limited = pack_current_a(p_mean, emf, r_pack)
        limited += was_limited
        u_est = max(emf - i_pack * r_pack, 1e-3)
        i_rms = max(math.sqrt(max(p_sq, 0.0)) / u_est, abs(i_pack))
        share = kin.charging_share[k]
        if share > 0:
            # charger: constant current, tapered at the cell's maximum voltage (CV)
            i_cv = (cell.voltage_max_v - ocv + state.u_rc1_v + state.u_rc2_v) / r0
            i_cell = min(charge_c_rate * cell.capacity_ah, max(i_cv, 0.0))
            if state.soc >= charge_soc_max:
                i_cell = 0.0  # charger stops at its SOC limit
            i_charge = -share * i_cell * npar
            i_rms = math.sqrt(share * (i_cell * npar - i_pack) ** 2 + (1 - share) * i_pack**2)
            i_pack += i_charge
        res = tecm.step_pack(state, i_pack, 1.0, amb_k, pack_current_rms_a=i_rms, hold="zoh")
        state = res.state
        i_prev = i_pack
        out["current_a"][k] = i_pack
        out["voltage_v"][k] = tecm.pack_voltage_v(res)
        out["soc_pct"][k] = 100.0 * res.soc
        out["temp_c"][k] = res.temp_k - KELVIN
        out["pack_heat_w"][k] = tecm.pack_heat_w(res)
        if share == 0:
            energy_j += i_pack * 0.5 * (out["voltage_v"][k] + out["voltage_v"][k - 1])
    table = {
        "time_s": kin.time_s,
        "speed_kmh": kin.speed_kmh,
        "accel_mps2": kin.accel_mps2,
        "accel_pedal_pct": kin.accel_pedal_pct,
        "brake_pedal_pct": kin.brake_pedal_pct,
        **out,
        "ambient_c": np.full(n, float(ambient_c)),
    }
    return DriveResult(
        table, charging, float(kin.position_m[-1]) / 1000.0, energy_j / 3.6e6, limited
    )


CYCLES = ("nedc", "bus-route")


def run_drive(
    cycle: str,
    profile: DriverProfile,
    vehicle: VehicleParameters,
    tecm: Tecm,
    soc: float,
    ambient_c: float,
    seed: int = 1,
    route_scale: float = 1.0,
    charging_s: float = 0.0,
    charge_c_rate: float = 2.0,
    progress: Callable[[float], None] | None = None,
) -> tuple[DriveResult, NDArray[np.str_]]:
    """Simulate `cycle` with `profile`; also returns each sample's district ("" on the NEDC)."""
    rng = np.random.default_rng([seed, _driver_key(profile.name)])
    if cycle == "nedc":
        planner: Planner = TracePlanner(*nedc())
    elif cycle == "bus-route":
        route = bus_route(seed, length_scale=route_scale, charging_s=charging_s)
        planner = RoutePlanner(route, profile, rng)
    else:
        raise ValueError(f"cycle must be one of {', '.join(CYCLES)}, got {cycle!r}")
    kin = drive_kinematics(vehicle, profile.response_s, planner, progress=progress)
    result = electrify(kin, vehicle, tecm, soc, ambient_c, charge_c_rate)
    if cycle == "nedc":
        districts = np.full(len(kin.time_s), "")
    else:
        districts = np.array([route.district_at(x) for x in kin.position_m])
    return result, districts


def _driver_key(name: str) -> int:
    """A stable integer per driver name (Python's hash() is salted per process)."""
    return int.from_bytes(name.encode(), "little") % (2**32)
