"""Driver model: a speed target, and a PI controller that turns it into pedal and brake.

The controller is the paper's eq. 14-16: u = k_p e + k_i int(e) on the speed error e,
added to a feedforward torque T_tq (the torque the target's acceleration and the road
load need): T_prop = max(0, u + T_tq) (eq. 15), accelerator pedal AP = T_prop / T_avail
x 100 % (eq. 16, with T_avail the torque the motor can give at this speed; the paper's
printed "T_max u_a" is not dimensionless). A negative u + T_tq is a brake demand: the
motor regenerates what it can, the friction brakes the rest. Gains follow from a
response time: k_p = delta m / response_s, so one profile works for any vehicle mass.

Where the target comes from:
- a trace (NEDC): speed against time;
- a bus route (`RoutePlanner`): the driver's own plan between standstills: accelerate
  at the leg's launch acceleration, cruise, brake at the leg's deceleration along
  v = sqrt(2 d x) so the bus stops at the stop; slow down for traffic ahead.

A profile holds per district how a driver drives: top speed, launch acceleration and
braking (typical and hardest), cruise speeds or a timetable. Profiles "A".."D" are
parameterised so their district statistics land near the paper's Tables 4-7 (the
timetable speed and idle ratio are the tables' mean speed and idle ratio, the
accelerations were adjusted until the simulated statistics matched, see
tests/test_driver.py); "gentle" and "aggressive" follow Table 3 (aggressive means
|a| >= 1 m/s2 occurs, gentle stays below).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..units import KMH_PER_MPS
from .cycles import BusRoute, Stop
from .vehicle import VehicleParameters


@dataclass(frozen=True)
class DistrictStyle:
    """How a driver drives in one district."""

    max_kmh: float
    accel_mps2: float  # typical launch acceleration (each leg draws 0.75-1.25 x)
    accel_peak_mps2: float  # the hardest launch in the district (one leg)
    decel_mps2: float  # typical braking, positive number
    decel_peak_mps2: float
    cruise_frac: tuple[float, float] = (0.75, 0.95)  # leg cruise / max_kmh (no timetable)
    schedule_kmh: float | None = None  # timetable mean speed, standstills included
    idle_ratio: float | None = None  # share of time at standstill the timetable implies

    def __post_init__(self) -> None:
        if (self.schedule_kmh is None) != (self.idle_ratio is None):
            raise ValueError("schedule_kmh and idle_ratio go together")


@dataclass(frozen=True)
class DriverProfile:
    name: str
    description: str
    response_s: float  # speed-error time constant of the PI controller
    districts: dict[str, DistrictStyle]


PEAK_OVERSHOOT = 1.05


def _table_style(
    max_kmh: float, mean_kmh: float, acc: tuple[float, float], dec: tuple[float, float], idle: float
) -> DistrictStyle:
    """A district style from a table row: (typical, peak) accel/decel, timetable, idle.

    The PI driver's catch-up after a launch makes the realised peak about
    `PEAK_OVERSHOOT` above its intent, so the intent is the table's peak divided by it.
    """
    return DistrictStyle(
        max_kmh, acc[0], acc[1] / PEAK_OVERSHOOT, dec[0], dec[1] / PEAK_OVERSHOOT,
        schedule_kmh=mean_kmh, idle_ratio=idle,
    )  # fmt: skip


_GENTLE = {
    d: DistrictStyle(v, 0.55, 0.8, 0.55, 0.8, cruise_frac=(0.75, 0.95))
    for d, v in (("A", 45.0), ("B", 40.0), ("C", 32.0))
}
_AGGRESSIVE = {
    d: DistrictStyle(v, 1.3, 2.0, 1.4, 2.3, cruise_frac=(0.85, 1.0))
    for d, v in (("A", 55.0), ("B", 50.0), ("C", 42.0))
}

PROFILES: dict[str, DriverProfile] = {
    "gentle": DriverProfile("gentle", "smooth: |a| < 1 m/s2 (Table 3)", 2.5, _GENTLE),
    "aggressive": DriverProfile("aggressive", "hard launches and braking (Table 3)", 0.8, _AGGRESSIVE),
    "A": DriverProfile("A", "paper driver A (Tables 4-7)", 1.2, {
        "A": _table_style(51.3, 16.6, (0.66, 2.00), (0.59, 1.89), 0.402),
        "B": _table_style(49.7, 14.8, (0.44, 1.96), (0.55, 2.11), 0.398),
        "C": _table_style(52.1, 11.6, (0.34, 1.14), (0.41, 1.42), 0.492),
    }),
    "B": DriverProfile("B", "paper driver B (Tables 4-7)", 1.5, {
        "A": _table_style(47.4, 20.7, (0.53, 1.53), (0.61, 1.64), 0.198),
        "B": _table_style(49.3, 14.7, (0.44, 2.06), (0.53, 1.79), 0.314),
        "C": _table_style(40.4, 11.1, (0.28, 1.28), (0.35, 1.78), 0.365),
    }),
    "C": DriverProfile("C", "paper driver C (Tables 4-7)", 0.8, {
        "A": _table_style(49.6, 20.4, (1.40, 2.71), (1.62, 2.55), 0.303),
        "B": _table_style(57.2, 15.4, (1.10, 2.78), (1.37, 2.72), 0.413),
        "C": _table_style(50.2, 18.4, (0.75, 2.12), (0.63, 1.84), 0.273),
    }),
    "D": DriverProfile("D", "paper driver D (Tables 4-7)", 1.2, {
        "A": _table_style(46.0, 20.2, (0.58, 2.01), (0.53, 1.88), 0.230),
        "B": _table_style(46.1, 14.9, (0.45, 1.63), (0.43, 1.48), 0.369),
        "C": _table_style(46.8, 8.8, (0.52, 1.64), (0.49, 1.40), 0.496),
    }),
}  # fmt: skip


# ---------------------------------------------------------------- PI controller (eq. 14-16)


@dataclass
class Command:
    """What the driver does this instant, as forces at the wheel and pedal positions."""

    motor_force_n: float  # > 0 traction, < 0 regenerative braking
    friction_force_n: float  # >= 0, opposes motion
    accel_pedal_pct: float
    brake_pedal_pct: float


class SpeedController:
    """PI on the speed error plus feedforward, with conditional-integration anti-windup."""

    def __init__(self, vehicle: VehicleParameters, response_s: float, integral_s: float = 4.0):
        if response_s <= 0:
            raise ValueError(f"response_s must be > 0, got {response_s}")
        self.vehicle = vehicle
        self.kp = vehicle.inertia_kg() / response_s
        self.ki = self.kp / integral_s
        self.integral = 0.0

    def command(self, v_ref: float, a_ref: float, v: float, dt: float) -> Command:
        veh = self.vehicle
        if v_ref <= 0.0 and v <= 0.0:
            self.integral = 0.0  # standing: brake held, nothing to integrate
            return Command(0.0, 0.0, 0.0, 0.0 if a_ref > 0 else 20.0)
        e = v_ref - v
        feedforward = veh.inertia_kg() * a_ref + veh.road_load_n(v)  # T_tq r / G
        demand = self.kp * e + self.ki * (self.integral + e * dt) + feedforward  # u + T_tq
        if demand >= 0:
            f_max = veh.traction_force_max_n(v)
            motor = min(demand, f_max)
            if demand <= f_max:
                self.integral += e * dt
            return Command(motor, 0.0, 100.0 * (motor / f_max), 0.0)
        brake = min(-demand, veh.brake_force_max_n())
        if -demand <= veh.brake_force_max_n():
            self.integral += e * dt
        regen = min(brake, veh.regen_force_max_n(v))
        return Command(-regen, brake - regen, 0.0, 100.0 * (brake / veh.brake_force_max_n()))


# ---------------------------------------------------------------- targets


class TracePlanner:
    """Follow a speed-against-time trace (a standard cycle)."""

    charging = False

    def __init__(self, time_s: np.ndarray, speed_kmh: np.ndarray):
        self.time_s = np.asarray(time_s, dtype=float)
        self.speed_mps = np.asarray(speed_kmh, dtype=float) / KMH_PER_MPS
        self.end_s = float(self.time_s[-1])

    def target(self, t: float, s: float, v: float, dt: float) -> tuple[float, float]:
        v0 = float(np.interp(t, self.time_s, self.speed_mps))
        v1 = float(np.interp(t + dt, self.time_s, self.speed_mps))
        return v1, (v1 - v0) / dt

    def finished(self, t: float) -> bool:
        return t >= self.end_s - 1e-9


@dataclass
class _Leg:
    stop: Stop
    cruise_mps: float
    accel_mps2: float
    decel_mps2: float
    phase: float


class RoutePlanner:
    """The driver's speed target along a bus route, leg by leg between standstills."""

    ARRIVE_M = 3.0  # within this of the stop and nearly still: arrived
    CRUISE_WOBBLE = 0.05  # real drivers hold speed only to about +-5 %
    WOBBLE_WAVELENGTH_M = 250.0

    def __init__(self, route: BusRoute, profile: DriverProfile, rng: np.random.Generator):
        missing = [name for name, _, _ in route.districts if name not in profile.districts]
        if missing:
            raise ValueError(f"driver {profile.name} has no style for district {missing[0]}")
        self.route = route
        self.profile = profile
        self.rng = rng
        self.stop_index = 0
        self.ref = 0.0
        self.wait_left_s = 0.0
        self.charging_left_s = 0.0
        self.done = False
        # per-district bookkeeping for timetable and idle steering
        self.moving_s = {d: 0.0 for d, _, _ in route.districts}
        self.idle_s = {d: 0.0 for d, _, _ in route.districts}
        self._peaks = self._choose_peak_legs()
        self.leg = self._new_leg(0.0)

    def _legs_in(self, district: str) -> list[int]:
        return [i for i, st in enumerate(self.route.stops) if self._leg_district(i) == district]

    def _leg_district(self, i: int) -> str:
        start = self.route.stops[i - 1].position_m if i > 0 else 0.0
        return self.route.district_at(start)

    def _choose_peak_legs(self) -> dict[str, tuple[int, int, int]]:
        """Per district: (hardest-launch leg, hardest-braking leg, fastest leg = longest)."""
        peaks = {}
        for d, _, _ in self.route.districts:
            legs = self._legs_in(d)
            if not legs:
                continue
            inside = [i for i in legs if self.route.stops[i].district == d and i > 0]
            legs = inside or legs  # a peak should happen in the district it is counted in
            lengths = [self._leg_length(i) for i in legs]
            peaks[d] = (
                int(self.rng.choice(legs)),
                int(self.rng.choice(legs)),
                legs[int(np.argmax(lengths))],
            )
        return peaks

    def _leg_length(self, i: int) -> float:
        start = self.route.stops[i - 1].position_m if i > 0 else 0.0
        return self.route.stops[i].position_m - start

    def _new_leg(self, position_m: float) -> _Leg:
        i = self.stop_index
        district = self._leg_district(i)
        style = self.profile.districts[district]
        peak_acc, peak_dec, fastest = self._peaks[district]
        a = (
            style.accel_peak_mps2
            if i == peak_acc
            else style.accel_mps2 * self.rng.uniform(0.75, 1.25)
        )
        d = (
            style.decel_peak_mps2
            if i == peak_dec
            else style.decel_mps2 * self.rng.uniform(0.75, 1.25)
        )
        a, d = min(a, style.accel_peak_mps2), min(d, style.decel_peak_mps2)
        v_max = style.max_kmh / KMH_PER_MPS / (1.0 + self.CRUISE_WOBBLE)
        length = self.route.stops[i].position_m - position_m
        if i == fastest:
            cruise = v_max
        elif style.schedule_kmh is None:
            cruise = v_max * self.rng.uniform(*style.cruise_frac)
        else:
            cruise = self._timetable_cruise(district, style, position_m, length, a, d, v_max)
        return _Leg(self.route.stops[i], cruise, a, d, float(self.rng.uniform(0, 2 * math.pi)))

    def _timetable_cruise(
        self,
        district: str,
        style: DistrictStyle,
        position_m: float,
        length: float,
        a: float,
        d: float,
        v_max: float,
    ) -> float:
        """Cruise speed that keeps the district's moving time on the timetable.

        A leg of length l at cruise v takes l/v + v (1/2a + 1/2d); solve it for v so that
        the district's moving time so far plus this leg meets the timetable.
        """
        assert style.schedule_kmh is not None and style.idle_ratio is not None
        v_moving = style.schedule_kmh / KMH_PER_MPS / (1.0 - style.idle_ratio)
        start = next(b[1] for b in self.route.districts if b[0] == district)
        done_m = max(0.0, position_m - start)
        t_goal = (done_m + length) / v_moving - self.moving_s[district]
        t_goal = float(np.clip(t_goal, 0.5 * length / v_moving, 2.0 * length / v_moving))
        k = 0.5 / a + 0.5 / d
        disc = t_goal * t_goal - 4.0 * length * k
        if disc < 0:
            return v_max
        return float(np.clip((t_goal - math.sqrt(disc)) / (2.0 * k), 2.0, v_max))

    def _wait_at(self, stop: Stop, district: str) -> float:
        style = self.profile.districts[district]
        if style.idle_ratio is None or stop.kind == "terminus":
            return stop.wait_s
        r = style.idle_ratio
        moving = self.moving_s[district]
        nxt = self.stop_index + 1
        if nxt < len(self.route.stops) and self._leg_district(nxt) == district:
            # count half the leg ahead, or the district's last leg goes without its share
            v_moving = style.schedule_kmh / KMH_PER_MPS / (1.0 - r)  # type: ignore[operator]
            moving += 0.5 * self._leg_length(nxt) / v_moving
        goal = r / (1.0 - r) * moving - self.idle_s[district]
        return float(np.clip(goal, 0.25 * stop.wait_s, 4.0 * stop.wait_s))

    def target(self, t: float, s: float, v: float, dt: float) -> tuple[float, float]:
        """Speed target for the next dt and its rate; advances legs, waits, charging."""
        district = self.route.district_at(s)
        if self.wait_left_s > 0 or self.charging_left_s > 0:
            self.idle_s[district] += dt
            if self.wait_left_s > 0:
                self.wait_left_s -= dt
            else:
                self.charging_left_s -= dt
            if self.wait_left_s <= 1e-9 and self.charging_left_s <= 1e-9:
                self._depart(s)
            return 0.0, 0.0
        leg = self.leg
        to_stop = leg.stop.position_m - s
        if to_stop < self.ARRIVE_M and v < 0.3:
            return self._arrive(district)
        self.moving_s[district] += dt
        wobble = 1.0 + self.CRUISE_WOBBLE * math.sin(
            2 * math.pi * s / self.WOBBLE_WAVELENGTH_M + leg.phase
        )
        v_cap = self.profile.districts[district].max_kmh / KMH_PER_MPS / (1.0 + self.CRUISE_WOBBLE)
        goal = min(
            min(leg.cruise_mps, v_cap) * wobble,
            math.sqrt(2.0 * leg.decel_mps2 * max(0.0, to_stop - 1.0)),
        )
        for sd in self.route.slowdowns:
            if sd.end_m < s or sd.start_m > leg.stop.position_m:
                continue
            v_sd = sd.speed_kmh / KMH_PER_MPS
            gap = max(0.0, sd.start_m - s)
            goal = min(goal, math.sqrt(v_sd * v_sd + 2.0 * leg.decel_mps2 * gap))
        new = min(max(goal, self.ref - leg.decel_mps2 * dt), self.ref + leg.accel_mps2 * dt)
        new = min(new, v + leg.accel_mps2 * 1.5)  # don't run away from a power-limited bus
        rate = (new - self.ref) / dt
        self.ref = max(new, 0.0)
        return self.ref, rate

    def _arrive(self, district: str) -> tuple[float, float]:
        stop = self.leg.stop
        self.ref = 0.0
        self.wait_left_s = self._wait_at(stop, district)
        if stop.kind == "terminus":
            self.charging_left_s = self.route.charging_s
        return 0.0, 0.0

    def _depart(self, s: float) -> None:
        self.wait_left_s = self.charging_left_s = 0.0
        if self.leg.stop.kind == "terminus":
            self.done = True
            return
        self.stop_index += 1
        self.leg = self._new_leg(s)

    @property
    def charging(self) -> bool:
        return self.charging_left_s > 0 and self.wait_left_s <= 0

    def finished(self, t: float) -> bool:
        return self.done
