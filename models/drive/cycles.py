"""Drive cycles: the NEDC from its regulatory definition, and a seeded city-bus route.

NEDC (UN ECE R83 / Directive 70/220/EEC as amended by 98/69/EC): four elementary urban
cycles (ECE-15, 195 s each) and one extra-urban cycle (EUDC, 400 s): 1180 s, about
11.0 km, 120 km/h top speed, 33.6 km/h mean. Built from the regulation's table of
operations (idle, constant acceleration, steady speed, gear-change holds), so the trace
is piecewise linear and its distance exact.

The bus route follows the paper's description (section 3.1, Figure 10): district A
suburban (wide roads, light traffic, far-apart stops), B urban (many traffic lights,
more traffic), C city centre (narrow roads, close stops, stop-and-go queues, long
idles). A route is geometry and traffic: stop positions with their dwell or red-light
wait, traffic slowdown zones, a terminus, optionally an opportunity charge there. It
is drawn from a seed and does not depend on who drives it, so different drivers can be
compared on the same route.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# ---------------------------------------------------------------- NEDC

# (duration_s, end_speed_kmh): each operation ramps linearly from the previous speed.
_ECE15 = (
    (11, 0), (4, 15), (8, 15), (2, 10), (3, 0),                     # first part
    (21, 0), (5, 15), (2, 15), (5, 32), (24, 32), (8, 10), (3, 0),  # second part
    (21, 0), (5, 15), (2, 15), (9, 35), (2, 35), (8, 50), (12, 50),  # third part
    (8, 35), (13, 35), (2, 35), (7, 10), (3, 0), (7, 0),
)  # fmt: skip
_EUDC = (
    (20, 0), (5, 15), (2, 15), (9, 35), (2, 35), (8, 50), (2, 50), (13, 70), (50, 70),
    (8, 50), (69, 50), (13, 70), (50, 70), (35, 100), (30, 100), (20, 120), (10, 120),
    (16, 80), (8, 50), (10, 0), (20, 0),
)  # fmt: skip


def nedc() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The NEDC at 1 Hz: (time_s 0..1180, speed_kmh), both length 1181."""
    ops = _ECE15 * 4 + _EUDC
    t_knots = np.concatenate([[0.0], np.cumsum([d for d, _ in ops], dtype=float)])
    v_knots = np.concatenate([[0.0], [float(v) for _, v in ops]])
    time_s = np.arange(0.0, t_knots[-1] + 1.0)
    return time_s, np.interp(time_s, t_knots, v_knots)


# ---------------------------------------------------------------- bus route


@dataclass(frozen=True)
class DistrictKind:
    """How a district's roads and traffic look (mean spacings, probabilities, ranges)."""

    name: str
    description: str
    length_m: float
    stop_spacing_m: float
    light_spacing_m: float
    red_probability: float
    red_wait_s: tuple[float, float]
    dwell_s: tuple[float, float]
    queue_stops_per_km: float  # stop-and-go: stop briefly in a queue
    queue_wait_s: tuple[float, float]
    slowdowns_per_km: float  # traffic ahead: slow down and speed up again
    slowdown_kmh: tuple[float, float]


DISTRICTS = {
    "A": DistrictKind("A", "suburban: wide roads, light traffic", 3000.0, 600.0, 1200.0,
                      0.4, (10.0, 40.0), (15.0, 35.0), 0.0, (0.0, 0.0), 0.7, (20.0, 35.0)),
    "B": DistrictKind("B", "urban: traffic lights and traffic flow", 2500.0, 500.0, 400.0,
                      0.5, (15.0, 50.0), (15.0, 35.0), 0.3, (3.0, 10.0), 1.2, (12.0, 25.0)),
    "C": DistrictKind("C", "city centre: stop-and-go, long idles", 2000.0, 450.0, 500.0,
                      0.45, (20.0, 60.0), (20.0, 45.0), 0.4, (3.0, 15.0), 0.8, (8.0, 18.0)),
}  # fmt: skip


@dataclass(frozen=True)
class Stop:
    """A point where the bus comes to a standstill, and for how long (before any driver)."""

    position_m: float
    kind: str  # "stop" (bus stop), "light" (red light), "queue" (stop-and-go), "terminus"
    wait_s: float
    district: str


@dataclass(frozen=True)
class Slowdown:
    """A stretch the traffic ahead limits to `speed_kmh`."""

    start_m: float
    end_m: float
    speed_kmh: float


@dataclass(frozen=True)
class BusRoute:
    """A one-way trip through the districts, ending at a terminus stop."""

    stops: tuple[Stop, ...]
    slowdowns: tuple[Slowdown, ...]
    districts: tuple[tuple[str, float, float], ...]  # (name, start_m, end_m)
    charging_s: float  # opportunity charge at the terminus (0: none)

    @property
    def length_m(self) -> float:
        return self.districts[-1][2]

    def district_at(self, position_m: float) -> str:
        for name, _, end in self.districts:
            if position_m < end:
                return name
        return self.districts[-1][0]


def _positions(rng: np.random.Generator, start: float, end: float, spacing: float) -> list[float]:
    """Points along [start, end) with spacing uniformly 0.6-1.4 x the mean."""
    out: list[float] = []
    x = start
    while True:
        x += spacing * rng.uniform(0.6, 1.4)
        if x >= end - 0.3 * spacing:
            return out
        out.append(x)


def bus_route(
    seed: int,
    districts: str = "ABC",
    length_scale: float = 1.0,
    charging_s: float = 0.0,
) -> BusRoute:
    """Draw a route through `districts` (e.g. "ABC"); `length_scale` shrinks it for tests."""
    if not districts or any(d not in DISTRICTS for d in districts):
        raise ValueError(f"districts must be letters of {''.join(DISTRICTS)}, got {districts!r}")
    if length_scale <= 0:
        raise ValueError(f"length_scale must be > 0, got {length_scale}")
    rng = np.random.default_rng(seed)
    stops: list[Stop] = []
    slowdowns: list[Slowdown] = []
    bounds: list[tuple[str, float, float]] = []
    start = 0.0
    for name in districts:
        kind = DISTRICTS[name]
        end = start + kind.length_m * length_scale
        bounds.append((name, start, end))
        points = [(x, "stop") for x in _positions(rng, start, end, kind.stop_spacing_m)]
        points += [(x, "light") for x in _positions(rng, start, end, kind.light_spacing_m)]
        n_queue = rng.poisson(kind.queue_stops_per_km * (end - start) / 1000.0)
        points += [(x, "queue") for x in rng.uniform(start + 50.0, end - 50.0, n_queue)]
        for x, what in sorted(points):
            if stops and x - stops[-1].position_m < 40.0:
                continue  # too close to the previous standstill to matter
            if what == "stop":
                wait = rng.uniform(*kind.dwell_s)
            elif what == "light":
                if rng.random() >= kind.red_probability:
                    continue  # green
                wait = rng.uniform(*kind.red_wait_s)
            else:
                wait = rng.uniform(*kind.queue_wait_s)
            stops.append(Stop(float(x), what, float(wait), name))
        n_slow = rng.poisson(kind.slowdowns_per_km * (end - start) / 1000.0)
        for x in np.sort(rng.uniform(start, end - 100.0, n_slow)):
            slowdowns.append(
                Slowdown(
                    float(x),
                    float(x + rng.uniform(60.0, 200.0)),
                    float(rng.uniform(*kind.slowdown_kmh)),
                )
            )
        start = end
    stops.append(Stop(start, "terminus", 10.0, districts[-1]))
    return BusRoute(tuple(stops), tuple(slowdowns), tuple(bounds), float(charging_s))


# ---------------------------------------------------------------- statistics

ACCEL_THRESHOLD_MPS2 = 0.1  # |a| below this is cruising (driving-cycle analysis convention)
IDLE_SPEED_KMH = 1.0


def drive_statistics(
    speed_kmh: NDArray[np.float64], accel_mps2: NDArray[np.float64]
) -> dict[str, float]:
    """The paper's Tables 4-7 quantities for a 1 Hz stretch of driving.

    Mean speed over all samples (idle included); mean acceleration over samples with
    a >= 0.1 m/s2, mean deceleration over a <= -0.1 m/s2; idle ratio = share of samples
    below 1 km/h.
    """
    acc = accel_mps2[accel_mps2 >= ACCEL_THRESHOLD_MPS2]
    dec = accel_mps2[accel_mps2 <= -ACCEL_THRESHOLD_MPS2]
    return {
        "max_speed_kmh": float(np.max(speed_kmh)),
        "mean_speed_kmh": float(np.mean(speed_kmh)),
        "max_accel_mps2": float(np.max(accel_mps2)),
        "mean_accel_mps2": float(np.mean(acc)) if acc.size else 0.0,
        "max_decel_mps2": float(np.min(accel_mps2)),
        "mean_decel_mps2": float(np.mean(dec)) if dec.size else 0.0,
        "idle_ratio": float(np.mean(speed_kmh < IDLE_SPEED_KMH)),
    }
