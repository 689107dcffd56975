"""Vehicle model: road load and limits against hand calculation, eq. 20 current, YAML
validation, energy per km of the city bus against the literature, regeneration."""

from functools import cache

import numpy as np
import pytest
import yaml

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.drive.driver import PROFILES
from packtherm.models.drive.simulation import run_drive
from packtherm.models.drive.vehicle import VehicleParameterError, pack_current_a, vehicle_from_dict

BUS = bundled("vehicles/city-bus.yaml")


@cache
def bus():
    return load_vehicle(BUS)


@cache
def drive(driver: str, cycle: str = "bus-route", scale: float = 0.5):
    cell = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
    tecm = Tecm(cell, PackLayout(bus().pack_series, bus().pack_parallel))
    return run_drive(cycle, PROFILES[driver], bus(), tecm, 0.9, 25.0, seed=3, route_scale=scale)


def test_table_11_values():
    v = bus()
    assert (v.mass_kg, v.drag_coefficient, v.frontal_area_m2) == (10500, 0.6, 6.0)
    assert (v.rolling_resistance, v.wheel_radius_m, v.rotating_mass_factor) == (0.015, 0.47825, 1.0)
    assert v.motor_power_max_w == 200e3 and v.gravity_mps2 == 9.8
    assert (v.pack_series, v.pack_parallel) == (160, 20)  # 512 V / 400 Ah of 3.2 V 20 Ah cells


def test_road_load_matches_physics():
    v = bus()
    speed = 10.0  # 36 km/h
    rolling = 10500 * 9.8 * 0.015
    aero = 0.5 * 1.2258 * 0.6 * 6.0 * speed**2  # 21.15 is rho/2 in km/h units
    assert v.road_load_n(speed) == pytest.approx(rolling + aero, rel=1e-3)
    assert v.road_load_n(0.0) == 0.0  # no rolling resistance at standstill


def test_traction_limits_torque_then_power():
    v = bus()
    f_torque = 2500 * 6.2 / 0.47825
    assert v.traction_force_max_n(1.0) == pytest.approx(f_torque)
    assert v.traction_force_max_n(20.0) == pytest.approx(200e3 / 20.0)
    assert v.traction_force_max_n(20.0) * 20.0 <= v.motor_power_max_w + 1e-6


def test_regen_is_limited_and_fades_out():
    v = bus()
    f = v.regen_force_max_n(15.0)
    assert f * 15.0 * v.drivetrain_efficiency == pytest.approx(v.regen_power_max_w)
    assert v.regen_force_max_n(0.5) < 0.5 * v.regen_force_max_n(5 / 3.6)
    assert v.regen_force_max_n(0.0) == 0.0
    # driving costs more than the wheel gets, braking returns less than the wheel gives
    assert v.battery_traction_power_w(1000.0, 10.0) == pytest.approx(1e4 / 0.88)
    assert v.battery_traction_power_w(-1000.0, 10.0) == pytest.approx(-1e4 * 0.88)


def test_pack_current_solves_eq_20_with_internal_resistance():
    emf, r = 520.0, 0.05
    for p in (150e3, 1e3, 0.0, -80e3):
        i, limited = pack_current_a(p, emf, r)
        assert not limited
        assert i * (emf - i * r) == pytest.approx(p, abs=1e-6)
        assert abs(i) < emf / (2 * r)  # the physical (high-voltage) root
    i, limited = pack_current_a(2 * emf**2 / (4 * r), emf, r)
    assert limited and i == pytest.approx(emf / (2 * r))


def test_btms_power():
    v = bus()
    assert v.btms_power_w(1000.0, cooled=False) == 0.0
    assert v.btms_power_w(1000.0, cooled=True) == pytest.approx(600 + 1000 / 2.5)


def test_passenger_car_loads_too():
    car = load_vehicle(bundled("vehicles/passenger-car.yaml"))
    assert car.mass_kg < bus().mass_kg and car.pack_series == 108


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("body", "mass_kg", -1),
        ("body", "mass_kg", "heavy"),
        ("drivetrain", "drivetrain_efficiency", 1.2),
        ("pack", "series", 1.5),
        ("body", "rotating_mass_factor", 0.9),
        ("body", "mass_kgg", 10500),  # a typo is an unknown key, not a silent extra
    ],
)
def test_validation_names_the_field_and_the_value(section, key, value):
    d = yaml.safe_load(BUS.read_text())
    d[section][key] = value
    with pytest.raises(VehicleParameterError) as err:
        vehicle_from_dict(d, origin="bus.yaml")
    msg = str(err.value)
    assert msg.startswith(f"bus.yaml: {section}.{key}: ") and "\n" not in msg
    assert repr(value) in msg or "unknown key" in msg


def test_missing_field_and_file(tmp_path):
    d = yaml.safe_load(BUS.read_text())
    del d["drivetrain"]["gear_ratio"]
    with pytest.raises(VehicleParameterError) as err:
        vehicle_from_dict(d, origin="bus.yaml")
    assert str(err.value) == "bus.yaml: drivetrain.gear_ratio: missing"
    with pytest.raises(VehicleParameterError, match="cannot read"):
        load_vehicle(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("body: [unclosed")
    with pytest.raises(VehicleParameterError, match="not valid YAML"):
        load_vehicle(tmp_path / "bad.yaml")


@pytest.mark.parametrize("driver", ["gentle", "aggressive", "C"])
def test_city_bus_energy_per_km_is_plausible(driver):
    """12 m battery-electric city buses use about 0.9-1.5 kWh/km at the battery in
    service (Lajunen, Transp. Res. C 38 (2014) 1-15: 0.9-1.3 kWh/km on urban cycles
    without heating; Gao et al., Energy 122 (2017) 588-600: ~1.2 kWh/km incl. HVAC).
    Our bus is empty (Table 11 curb mass) with HVAC off, so the low end: 0.7-1.4."""
    result, _ = drive(driver)
    per_km = result.drive_energy_kwh / result.distance_km
    assert 0.7 < per_km < 1.4


def test_energy_balance_of_the_nedc():
    """Battery energy = wheel energy through the drivetrain + auxiliaries (+ I^2 R losses
    inside the pack, which the pack's terminal energy excludes)."""
    result, _ = drive("gentle", "nedc")
    tb = result.table
    v = bus()
    # Independent estimate from the trace: road load + inertia at 1 Hz, eq. 17-19.
    speed = tb["speed_kmh"] / 3.6
    mid = 0.5 * (speed[1:] + speed[:-1])
    acc = np.diff(speed)
    force = np.array([v.road_load_n(s) for s in mid]) + v.inertia_kg() * acc
    wheel = force * mid
    regen_cap = np.array([v.regen_force_max_n(s) * s for s in mid])
    battery = np.where(wheel > 0, wheel / 0.88, np.maximum(wheel, -regen_cap) * 0.88)
    estimate_kwh = (battery.sum() + v.aux_power_w * len(mid)) / 3.6e6
    assert result.drive_energy_kwh == pytest.approx(estimate_kwh, rel=0.05)


def test_regen_returns_charge():
    result, _ = drive("aggressive")
    tb = result.table
    braking = (tb["accel_mps2"] < -0.5) & (tb["speed_kmh"] > 15)
    assert braking.sum() > 20
    assert np.all(tb["current_a"][braking] < 0)
    d_soc = np.diff(tb["soc_pct"])
    assert np.all(d_soc[braking[1:]] > 0)  # SOC rises during braking
