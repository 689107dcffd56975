"""Driver model: PI tracking (eq. 14-16), pedal ranges, Table 3 styles, and profiles A-D
against the paper's Tables 4-7."""

from functools import cache

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.drive.cycles import bus_route, drive_statistics, nedc
from packtherm.models.drive.driver import PROFILES, RoutePlanner, SpeedController, TracePlanner
from packtherm.models.drive.simulation import drive_kinematics, run_drive

BUS = load_vehicle(bundled("vehicles/city-bus.yaml"))
TECM = Tecm(load_cell_parameters(bundled("cells/lfp-20ah.yaml")), PackLayout(160, 20))

# Paper Tables 4-7: driver -> district -> (max speed km/h, mean speed km/h, max accel,
# mean accel, max decel, mean decel m/s2, idle ratio).
PAPER = {
    "A": {"A": (51.3, 16.6, 2.00, 0.59, -1.89, -0.53, 0.402),
          "B": (49.7, 14.8, 1.96, 0.45, -2.11, -0.54, 0.398),
          "C": (52.1, 11.6, 1.14, 0.38, -1.42, -0.45, 0.492)},
    "B": {"A": (47.4, 20.7, 1.53, 0.47, -1.64, -0.56, 0.198),
          "B": (49.3, 14.7, 2.06, 0.46, -1.79, -0.50, 0.314),
          "C": (40.4, 11.1, 1.28, 0.29, -1.78, -0.37, 0.365)},
    "C": {"A": (49.6, 20.4, 2.71, 1.04, -2.55, -1.01, 0.303),
          "B": (57.2, 15.4, 2.78, 0.94, -2.72, -1.02, 0.413),
          "C": (50.2, 18.4, 2.12, 0.72, -1.84, -0.65, 0.273)},
    "D": {"A": (46.0, 20.2, 2.01, 0.55, -1.88, -0.50, 0.230),
          "B": (46.1, 14.9, 1.63, 0.47, -1.48, -0.44, 0.369),
          "C": (46.8, 8.8, 1.64, 0.50, -1.40, -0.46, 0.496)},
}  # fmt: skip
KEYS = ("max_speed_kmh", "mean_speed_kmh", "max_accel_mps2", "mean_accel_mps2",
        "max_decel_mps2", "mean_decel_mps2", "idle_ratio")  # fmt: skip
# Relative tolerance on trips the profiles were NOT tuned on (tuning used seeds 1-4,
# this test uses 5-8), statistics averaged over the four trips as the paper's are over a
# month of trips. Worst errors reached: max speed 7 %, mean speed 10 %, max accel 2 %,
# mean accel 11 %, max decel 3 %, mean decel 13 %, idle ratio 6 %. Max accel/decel are
# tight because a profile sets its peak launch; mean speed is loosest because short
# legs limit how fast a slow-accelerating driver can go.
TOLERANCE = {"max_speed_kmh": 0.10, "mean_speed_kmh": 0.15, "max_accel_mps2": 0.05,
             "mean_accel_mps2": 0.15, "max_decel_mps2": 0.05, "mean_decel_mps2": 0.15,
             "idle_ratio": 0.10}  # fmt: skip
TEST_SEEDS = (5, 6, 7, 8)


@cache
def route_drive(driver: str, seed: int, scale: float = 1.0):
    return run_drive(
        "bus-route", PROFILES[driver], BUS, TECM, 0.9, 25.0, seed=seed, route_scale=scale
    )


def test_pi_reaches_a_constant_target_without_steady_state_error():
    t = np.array([0.0, 10.0, 120.0])
    v = np.array([0.0, 30.0, 30.0])
    kin = drive_kinematics(BUS, 1.5, TracePlanner(t, v))
    assert kin.speed_kmh[-1] == pytest.approx(30.0, abs=0.05)  # integral action
    assert kin.accel_pedal_pct[-1] > 0  # holding speed needs traction against road load


def test_pedal_and_brake_ranges():
    ctrl = SpeedController(BUS, 0.5)
    full = ctrl.command(20.0, 5.0, 1.0, 0.1)  # far more than the motor can give
    assert full.accel_pedal_pct == pytest.approx(100.0) and full.brake_pedal_pct == 0.0
    assert full.motor_force_n == pytest.approx(BUS.traction_force_max_n(1.0))
    hard = SpeedController(BUS, 0.5).command(0.0, -8.0, 15.0, 0.1)  # panic stop at 54 km/h
    assert hard.accel_pedal_pct == 0.0 and hard.brake_pedal_pct == pytest.approx(100.0)
    assert -hard.motor_force_n == pytest.approx(BUS.regen_force_max_n(15.0))  # regen first
    assert hard.friction_force_n > 0  # friction brakes take the rest


def test_nedc_is_tracked():
    t, v = nedc()
    kin = drive_kinematics(BUS, PROFILES["gentle"].response_s, TracePlanner(t, v))
    assert len(kin.time_s) == len(t)
    assert np.max(np.abs(kin.speed_kmh - v)) < 2.5
    assert np.trapezoid(kin.speed_kmh, kin.time_s) / 3600 == pytest.approx(11.0, abs=0.1)
    assert np.all((kin.accel_pedal_pct >= 0) & (kin.accel_pedal_pct <= 100))


def test_table_3_gentle_stays_below_and_aggressive_exceeds_1_mps2():
    gentle, _ = route_drive("gentle", 1, 0.5)
    aggressive, _ = route_drive("aggressive", 1, 0.5)
    assert np.max(np.abs(gentle.table["accel_mps2"])) < 1.0
    a = aggressive.table["accel_mps2"]
    assert np.sum(a >= 1.0) > 10 and np.sum(a <= -1.0) > 10


def test_route_is_driven_to_the_terminus_with_every_stop():
    route = bus_route(2, length_scale=0.3)
    planner = RoutePlanner(route, PROFILES["B"], np.random.default_rng(0))
    kin = drive_kinematics(BUS, PROFILES["B"].response_s, planner)
    assert kin.position_m[-1] == pytest.approx(route.length_m, abs=RoutePlanner.ARRIVE_M)
    assert kin.speed_kmh[-1] == 0.0
    stopped = kin.speed_kmh == 0
    for stop in route.stops:
        near = np.abs(kin.position_m - stop.position_m) < RoutePlanner.ARRIVE_M + 1
        assert np.any(near & stopped), f"did not stop at {stop}"


def test_profiles_a_to_d_match_tables_4_to_7():
    failures = []
    for driver, districts in PAPER.items():
        stats = {d: [] for d in districts}
        for seed in TEST_SEEDS:
            result, where = route_drive(driver, seed)
            tb = result.table
            for d in districts:
                m = where == d
                stats[d].append(drive_statistics(tb["speed_kmh"][m], tb["accel_mps2"][m]))
        for d, paper in districts.items():
            for key, ref in zip(KEYS, paper, strict=True):
                sim = float(np.mean([s[key] for s in stats[d]]))
                if abs(sim / ref - 1) > TOLERANCE[key]:
                    failures.append(f"driver {driver} district {d} {key}: {sim:.2f} vs {ref:.2f}")
    assert not failures, "\n".join(failures)


def test_profiles_are_distinct_like_the_paper():
    """Driver C is the hardest accelerator in every district (Table 5), D the slowest in C."""
    mean_acc = {}
    for driver in "ABCD":
        result, where = route_drive(driver, 5)
        tb = result.table
        mean_acc[driver] = {
            d: drive_statistics(tb["speed_kmh"][where == d], tb["accel_mps2"][where == d])
            for d in "ABC"
        }
    for d in "ABC":
        assert max("ABCD", key=lambda x: mean_acc[x][d]["mean_accel_mps2"]) == "C"
    assert min("ABCD", key=lambda x: mean_acc[x]["C"]["mean_speed_kmh"]) == "D"
