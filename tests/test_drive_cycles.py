"""NEDC against its regulatory figures; bus-route generator invariants; drive statistics."""

import numpy as np
import pytest

from packtherm.models.drive.cycles import DISTRICTS, bus_route, drive_statistics, nedc


def _km(time_s, speed_kmh):
    return float(np.trapezoid(speed_kmh, time_s)) / 3600.0


def test_nedc_invariants():
    t, v = nedc()
    assert t[0] == 0 and t[-1] == 1180 and np.all(np.diff(t) == 1.0)
    assert v[0] == 0 and v[-1] == 0
    assert v.max() == 120.0
    # Regulation: about 11.0 km (11.007-11.023 km in published tables), mean 33.6 km/h.
    assert _km(t, v) == pytest.approx(11.0, abs=0.05)
    assert _km(t, v) / (1180 / 3600) == pytest.approx(33.6, abs=0.2)


def test_nedc_parts():
    t, v = nedc()
    ece = [v[i * 195 : (i + 1) * 195 + 1] for i in range(4)]
    for part in ece[1:]:
        np.testing.assert_array_equal(part, ece[0])  # four identical urban cycles
    assert ece[0].max() == 50.0
    # ECE-15: 195 s, about 1.01 km; EUDC: 400 s, 6.955 km, top speed 120 km/h.
    assert _km(t[:196], v[:196]) == pytest.approx(1.013, abs=0.01)
    assert _km(t[780:], v[780:]) == pytest.approx(6.955, abs=0.005)
    a = np.diff(v) / 3.6
    assert a[:780].max() == pytest.approx(15 / 3.6 / 4, abs=1e-9)  # 1.04 m/s2, the hardest urban
    assert a.min() == pytest.approx(-50 / 3.6 / 10, abs=1e-9)  # EUDC final stop, -1.39 m/s2


def test_bus_route_is_seeded_and_ordered():
    r1, r2, r3 = bus_route(7), bus_route(7), bus_route(8)
    assert r1 == r2
    assert r1 != r3
    pos = [s.position_m for s in r1.stops]
    assert np.all(np.diff(pos) > 0)
    assert r1.stops[-1].kind == "terminus" and pos[-1] == r1.length_m
    assert [d for d, _, _ in r1.districts] == ["A", "B", "C"]
    assert r1.length_m == pytest.approx(sum(DISTRICTS[d].length_m for d in "ABC"))
    assert all(s.wait_s > 0 for s in r1.stops)
    assert {s.kind for s in r1.stops if s.district == "A"} <= {"stop", "light"}  # no queues


def test_centre_waits_longer_than_suburbs():
    """Standing time the route imposes per km (dwell + red lights + queues): A < B < C."""
    wait_per_km = {d: [] for d in "ABC"}
    for seed in range(10):
        r = bus_route(seed)
        for name, start, end in r.districts:
            wait = sum(s.wait_s for s in r.stops if s.district == name and s.kind != "terminus")
            wait_per_km[name].append(wait / ((end - start) / 1000))
    assert np.mean(wait_per_km["A"]) < np.mean(wait_per_km["B"]) < np.mean(wait_per_km["C"])


def test_bus_route_scale_and_bad_input():
    assert bus_route(1, length_scale=0.2).length_m == pytest.approx(0.2 * 7500.0)
    with pytest.raises(ValueError, match="districts"):
        bus_route(1, districts="AX")
    with pytest.raises(ValueError, match="length_scale"):
        bus_route(1, length_scale=0)


def test_drive_statistics_on_a_known_trace():
    # 10 s idle, 10 s at +1 m/s2 to 36 km/h, 10 s steady, 5 s at -2 m/s2, 5 s idle
    a = np.r_[np.zeros(10), np.ones(10), np.zeros(10), -2 * np.ones(5), np.zeros(5)]
    v = np.r_[0.0, np.cumsum(a)][1:] * 3.6
    st = drive_statistics(v, a)
    assert st["max_speed_kmh"] == pytest.approx(36.0)
    assert st["max_accel_mps2"] == 1.0 and st["mean_accel_mps2"] == 1.0
    assert st["max_decel_mps2"] == -2.0 and st["mean_decel_mps2"] == -2.0
    assert st["idle_ratio"] == pytest.approx(16 / 40)  # the stop sample is idle too
    assert st["mean_speed_kmh"] == pytest.approx(np.mean(v))
