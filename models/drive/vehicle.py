"""Vehicle longitudinal dynamics and power flow (paper eq. 17-20, Table 11).

Road load (eq. 17-18): F = m g f + C_D A u^2 / 21.15 (u in km/h, F in N; the constant is
the textbook form of rho/2 with rho = 1.2258 kg/m3) + delta m dv/dt, no grade (the paper's
routes are flat). The motor delivers at most min(T_max G / r, P_max / v) at the wheel;
battery power is wheel power / eta when driving (eq. 19) and wheel power * eta when
braking regeneratively, limited to `regen_power_max_w` and faded out below
`regen_min_speed_kmh`; friction brakes take the rest. Pack current follows eq. 20,
I = (P_trac + P_aux + P_rad) / U_pack, solved together with the pack's internal
resistance (U_pack = E - I R), so the current is consistent with the voltage it causes.
P_rad, the thermal-management power, is a pump/fan base load plus the heat the
cooling removes divided by a chiller COP, and zero when the pack is not cooled.

Parameters are data: a vehicle YAML (`schema: packtherm.vehicle/1`, see
deploy/vehicles/city-bus.yaml), validated by `vehicle_from_dict` (`packtherm.drivers.vehicle_file`
reads the file).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..document import Fields
from ..units import KMH_PER_MPS

SCHEMA = "packtherm.vehicle/1"
AIR_CONSTANT = 21.15  # eq. 18: C_D A u^2 / 21.15 with u in km/h gives newtons


class VehicleParameterError(ValueError):
    """A vehicle file is invalid; the message names the field."""


@dataclass(frozen=True)
class VehicleParameters:
    """Everything the longitudinal model needs, SI units with the unit in the name."""

    name: str
    mass_kg: float
    drag_coefficient: float
    frontal_area_m2: float
    rolling_resistance: float
    wheel_radius_m: float
    rotating_mass_factor: float
    gravity_mps2: float
    motor_power_max_w: float
    motor_torque_max_nm: float
    gear_ratio: float
    drivetrain_efficiency: float
    regen_power_max_w: float
    regen_min_speed_kmh: float
    brake_decel_max_mps2: float
    aux_power_w: float
    btms_base_power_w: float
    btms_cop: float
    pack_series: int
    pack_parallel: int

    # ------------------------------------------------------------------ forces

    def road_load_n(self, speed_mps: float) -> float:
        """Rolling (only while moving) plus aerodynamic resistance, eq. 18 without inertia."""
        u_kmh = speed_mps * KMH_PER_MPS
        rolling = (
            self.mass_kg * self.gravity_mps2 * self.rolling_resistance if speed_mps > 0 else 0.0
        )
        return rolling + self.drag_coefficient * self.frontal_area_m2 * u_kmh * u_kmh / AIR_CONSTANT

    def inertia_kg(self) -> float:
        return self.rotating_mass_factor * self.mass_kg

    def traction_force_max_n(self, speed_mps: float) -> float:
        """Wheel force the motor can give at this speed: torque-limited, then power-limited."""
        f_torque = self.motor_torque_max_nm * self.gear_ratio / self.wheel_radius_m
        if speed_mps <= 0:
            return f_torque
        return min(f_torque, self.motor_power_max_w / speed_mps)

    def brake_force_max_n(self) -> float:
        return self.inertia_kg() * self.brake_decel_max_mps2

    def regen_force_max_n(self, speed_mps: float) -> float:
        """Largest braking force the motor absorbs: power-limited, faded out at low speed."""
        v_min = self.regen_min_speed_kmh / KMH_PER_MPS
        if speed_mps <= 0:
            return 0.0
        fade = min(1.0, speed_mps / v_min) if v_min > 0 else 1.0
        f_power = self.regen_power_max_w / (speed_mps * self.drivetrain_efficiency)
        f_torque = self.motor_torque_max_nm * self.gear_ratio / self.wheel_radius_m
        return fade * min(f_power, f_torque)

    # ------------------------------------------------------------------ power flow

    def battery_traction_power_w(self, wheel_force_n: float, speed_mps: float) -> float:
        """Electrical power of the drive (eq. 19); negative when regenerating.

        `wheel_force_n` is the motor's share of the wheel force (friction braking excluded).
        """
        p_wheel = wheel_force_n * speed_mps
        if p_wheel >= 0:
            return p_wheel / self.drivetrain_efficiency
        return p_wheel * self.drivetrain_efficiency

    def btms_power_w(self, heat_removed_w: float, cooled: bool) -> float:
        """P_rad of eq. 20: thermal-management power, zero for an uncooled pack."""
        if not cooled:
            return 0.0
        return self.btms_base_power_w + max(heat_removed_w, 0.0) / self.btms_cop


def pack_current_a(power_w: float, emf_v: float, resistance_ohm: float) -> tuple[float, bool]:
    """Pack current drawing `power_w` from a source E with internal resistance R (eq. 20).

    Solves P = I (E - I R) for the physical root; if P exceeds the source's maximum
    E^2 / 4R the current at maximum power is returned with `limited=True`.
    """
    if resistance_ohm <= 0:
        return power_w / emf_v, False
    disc = emf_v * emf_v - 4.0 * resistance_ohm * power_w
    if disc < 0:
        return emf_v / (2.0 * resistance_ohm), True
    # Numerically stable form of (E - sqrt(disc)) / 2R, also for P < 0 (charging).
    return 2.0 * power_w / (emf_v + math.sqrt(disc)), False


# ------------------------------------------------------------------ file format

_SECTIONS: dict[str, tuple[str, ...]] = {
    "body": (
        "mass_kg",
        "drag_coefficient",
        "frontal_area_m2",
        "rolling_resistance",
        "wheel_radius_m",
        "rotating_mass_factor",
        "gravity_mps2",
    ),
    "drivetrain": (
        "motor_power_max_w",
        "motor_torque_max_nm",
        "gear_ratio",
        "drivetrain_efficiency",
        "regen_power_max_w",
        "regen_min_speed_kmh",
        "brake_decel_max_mps2",
    ),
    "auxiliary": ("aux_power_w", "btms_base_power_w", "btms_cop"),
    "pack": ("series", "parallel"),
}
_POSITIVE = {
    "mass_kg",
    "frontal_area_m2",
    "wheel_radius_m",
    "gravity_mps2",
    "motor_power_max_w",
    "motor_torque_max_nm",
    "gear_ratio",
    "brake_decel_max_mps2",
    "btms_cop",
}
_FRACTION = {"drivetrain_efficiency"}  # (0, 1]


def vehicle_from_dict(d: dict[str, Any], origin: str = "vehicle") -> VehicleParameters:
    """Validate a parsed vehicle file; the first problem raises, naming its field."""
    f = Fields(d, VehicleParameterError, origin)
    f.reject_unknown(("schema", "name", "sources", *_SECTIONS))
    if d.get("schema") != SCHEMA:
        raise f.fail("schema", f"must be {SCHEMA!r}, got {d.get('schema')!r}")
    values: dict[str, Any] = {"name": str(d.get("name", origin))}
    for name, keys in _SECTIONS.items():
        section = f.section(name)
        section.reject_unknown(keys)
        for key in keys:
            if name == "pack":
                values[f"pack_{key}"] = int(section.number(key, integer=True, ge=1))
            elif key in _POSITIVE:
                values[key] = section.number(key, gt=0)
            elif key in _FRACTION:
                values[key] = section.number(key, gt=0, le=1)
            else:
                values[key] = section.number(key, ge=0)
    if values["rotating_mass_factor"] < 1:
        raise f.section("body").fail(
            "rotating_mass_factor", f"must be >= 1, got {values['rotating_mass_factor']!r}"
        )
    return VehicleParameters(**values)
