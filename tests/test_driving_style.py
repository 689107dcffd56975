"""Style labels (Table 3) and the seven behaviour variables against hand/brute-force values."""

import numpy as np
import pytest

from packtherm.models.style.features import (
    BUS,
    CAR,
    FEATURE_NAMES,
    FeatureError,
    FeatureSettings,
    StyleThresholds,
    aggressive_mask,
    behaviour_features,
    range_features,
    segment_features,
    style_of,
    window_features,
    window_style,
)


def test_table3_bounds_are_inclusive_and_configurable():
    a = [1.0, 0.999, -1.0, -0.999, 2.5, -3.0, 0.0, 2.0, -2.0]
    assert aggressive_mask(a, BUS).tolist() == [1, 0, 1, 0, 1, 1, 0, 1, 1]
    assert aggressive_mask(a, CAR).tolist() == [0, 0, 0, 0, 1, 1, 0, 1, 1]
    assert StyleThresholds.symmetric(2.0) == CAR
    assert [style_of(x, BUS) for x in a[:2]] == ["aggressive", "gentle"]


def test_scalar_and_array_labels_agree():
    a = np.random.default_rng(0).normal(0, 1.2, 500)
    thr = StyleThresholds(1.3, -0.7)
    assert [style_of(x, thr) == "aggressive" for x in a] == aggressive_mask(a, thr).tolist()


@pytest.mark.parametrize("accel, decel", [(0.0, -1.0), (1.0, 0.0), (float("nan"), -1.0)])
def test_bad_thresholds_are_refused(accel, decel):
    with pytest.raises(FeatureError, match="threshold"):
        StyleThresholds(accel, decel)


def test_features_by_hand():
    v = [0.0, 0.0, 10.0, 20.0, 30.0, 20.0, 0.5, 0.0]
    a = [0.0, 0.05, 1.5, 0.5, 0.0, -0.8, -2.0, 0.0]
    f = behaviour_features(v, a)
    assert list(f) == list(FEATURE_NAMES)
    assert f["mean_speed_kmh"] == pytest.approx(80.5 / 8)
    assert f["max_speed_kmh"] == 30.0
    assert f["mean_accel_mps2"] == pytest.approx(1.0)  # 1.5 and 0.5; 0.05 is in the dead band
    assert f["max_accel_mps2"] == 1.5
    assert f["mean_decel_mps2"] == pytest.approx(-1.4)
    assert f["max_decel_mps2"] == -2.0
    assert f["idle_ratio"] == pytest.approx(4 / 8)  # 0, 0, 0.5, 0 km/h are below 1 km/h
    wider = behaviour_features(v, a, FeatureSettings(dead_band_mps2=0.6, idle_speed_kmh=0.1))
    assert wider["mean_accel_mps2"] == 1.5 and wider["mean_decel_mps2"] == pytest.approx(-1.4)
    assert wider["idle_ratio"] == pytest.approx(3 / 8)


def test_standing_vehicle_has_zero_acceleration_features():
    f = behaviour_features(np.zeros(30), np.zeros(30))
    assert (f["mean_accel_mps2"], f["max_accel_mps2"]) == (0.0, 0.0)
    assert (f["mean_decel_mps2"], f["max_decel_mps2"]) == (0.0, 0.0)
    assert f["idle_ratio"] == 1.0


def _drive(n=400, seed=1, uniform=True):
    rng = np.random.default_rng(seed)
    dt = np.ones(n) if uniform else rng.uniform(0.4, 1.6, n)
    t = np.cumsum(dt)
    a = rng.normal(0.0, 0.9, n)
    v = np.abs(np.cumsum(a * dt) * 3.6) % 70.0
    v[rng.random(n) < 0.2] = 0.0
    return t, v, a


def test_segments_by_column_match_their_samples():
    _, v, a = _drive()
    labels = np.array(["B"] * 100 + ["A"] * 100 + ["B"] * 50 + ["C"] * 150)
    per = segment_features(v, a, labels)
    assert list(per) == ["B", "A", "C"]  # order of first appearance
    for name, f in per.items():
        assert f == behaviour_features(v[labels == name], a[labels == name])
    numeric = segment_features(v, a, np.where(labels == "A", 1.0, 2.0))
    assert list(numeric) == [2.0, 1.0] and numeric[1.0] == per["A"]


def test_time_ranges_select_start_inclusive_end_exclusive():
    t, v, a = _drive()
    per = range_features(t, v, a, [("early", 1.0, 101.0), ("late", 300.0, 1e9)])
    assert per["early"] == behaviour_features(v[:100], a[:100])
    assert per["late"] == behaviour_features(v[299:], a[299:])
    with pytest.raises(FeatureError, match="holds no samples"):
        range_features(t, v, a, [("none", 1e6, 2e6)])
    with pytest.raises(FeatureError, match="not after start"):
        range_features(t, v, a, [("backwards", 50.0, 10.0)])


@pytest.mark.parametrize("uniform", [True, False])
def test_sliding_window_equals_brute_force(uniform):
    t, v, a = _drive(uniform=uniform)
    window = 37.5
    got = window_features(t, v, a, window)
    share, mean_abs = window_style(t, a, window, BUS)
    for i in range(t.size):
        sel = (t > t[i] - window) & (t <= t[i])
        want = behaviour_features(v[sel], a[sel])
        for name in FEATURE_NAMES:
            assert got[name][i] == pytest.approx(want[name], abs=1e-9), (i, name)
        assert share[i] == pytest.approx(np.mean(aggressive_mask(a[sel])), abs=1e-12)
        assert mean_abs[i] == pytest.approx(np.mean(np.abs(a[sel])), abs=1e-9)


@pytest.mark.parametrize(
    "speed, accel, match",
    [
        ([1.0, float("nan")], [0.0, 0.0], "speed_kmh: sample 1"),
        ([1.0, 2.0], [0.0, float("inf")], "accel_mps2: sample 1"),
        ([1.0, -2.0], [0.0, 0.0], "negative"),
        ([1.0, 2.0], [0.0], "equal 1-D"),
        ([], [], "no samples"),
    ],
)
def test_bad_samples_raise_a_clear_error(speed, accel, match):
    with pytest.raises(FeatureError, match=match):
        behaviour_features(speed, accel)


def test_window_needs_increasing_time_and_positive_width():
    with pytest.raises(FeatureError, match="sample 2"):
        window_style([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], 10.0)
    with pytest.raises(FeatureError, match="window"):
        window_style([0.0, 1.0], [0.0, 0.0], 0.0)
