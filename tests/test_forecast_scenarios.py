"""Scenarios produce the documented future inputs."""

from __future__ import annotations

import numpy as np
import pytest

from packtherm.models.forecast.channels import (
    CHANNELS,
    I_ACCEL,
    I_AMBIENT,
    I_CURRENT,
    I_SOC,
    I_VOLTAGE,
)
from packtherm.models.forecast.scenarios import (
    ScenarioError,
    ScenarioSettings,
    build_scenario,
    charging,
    replay_ends,
    same_mode_mask,
)
from packtherm.models.style.tracker import StyleTracker


def _history(n: int = 700) -> np.ndarray:
    rng = np.random.default_rng(0)
    t = np.arange(n, dtype=float)
    raw = np.zeros((n, len(CHANNELS)))
    raw[:, I_CURRENT] = 100 + 50 * np.sin(t / 20) + rng.normal(0, 5, n)
    raw[:, I_VOLTAGE] = 520 - 0.05 * raw[:, I_CURRENT]
    raw[:, 2] = 30 + 10 * np.sin(t / 50)
    raw[:, I_ACCEL] = 0.5 * np.sin(t / 7) * (1 + (t > n - 200))  # harder in the last 200 s
    raw[:, I_SOC] = 0.9 - 1e-5 * t
    raw[:, 5] = 40.0
    raw[:, I_AMBIENT] = 20 + t / n  # ambient drifts: replays hold the present one
    return raw


def test_recent_replays_the_last_horizon():
    raw = _history()
    sc = build_scenario("recent", raw, 120)
    fut = sc.members[0]
    assert sc.members.shape == (1, 120, len(CHANNELS))
    np.testing.assert_array_equal(fut[:, I_CURRENT], raw[-120:, I_CURRENT])
    np.testing.assert_array_equal(fut[:, I_AMBIENT], raw[-1, I_AMBIENT])
    # SOC continues from now by the replayed changes
    np.testing.assert_allclose(fut[:, I_SOC], raw[-1, I_SOC] - 1e-5 * np.arange(1, 121), atol=1e-12)


def test_hold_and_a_short_history_is_cycled():
    raw = _history(50)
    hold = build_scenario("hold", raw, 120).members[0]
    np.testing.assert_array_equal(hold, np.repeat(raw[-1:], 120, axis=0))
    rec = build_scenario("recent", raw, 120).members[0]
    np.testing.assert_array_equal(rec[:50, I_CURRENT], raw[:, I_CURRENT])
    np.testing.assert_array_equal(rec[50:100, I_CURRENT], raw[:, I_CURRENT])
    assert np.all(np.diff(rec[:, I_SOC]) <= 0)  # the wrap does not jump SOC back up


def test_aggressive_scales_to_the_style_envelope():
    raw = _history()
    s = ScenarioSettings()
    tracker = StyleTracker(windows_s=(60, 600))
    for a in raw[:, I_ACCEL]:
        tracker.update(a)
    snap = tracker.snapshot()
    env = max(w.mean_abs_accel_mps2 for w in snap.windows)
    recent = np.mean(np.abs(raw[-120:, I_ACCEL]))
    k_expected = min(s.aggressive_max, max(1.0, env / recent * (1 + s.aggressive_margin)))
    sc = build_scenario("aggressive", raw, 120, s, style=snap)
    assert sc.aggressive_factor == pytest.approx(k_expected)
    # without a tracker snapshot the same statistics come from the history itself
    assert build_scenario("aggressive", raw, 120, s).aggressive_factor == pytest.approx(k_expected)
    fut, base = sc.members[0], raw[-120:]
    k = sc.aggressive_factor
    np.testing.assert_allclose(fut[:, I_ACCEL], k * base[:, I_ACCEL])
    np.testing.assert_allclose(fut[:, I_CURRENT], k * base[:, I_CURRENT])
    assert np.all(fut[:, 5] <= 100.0)
    rest_v = raw[np.argmin(np.abs(raw[:, I_CURRENT])), I_VOLTAGE]
    np.testing.assert_allclose(fut[:, I_VOLTAGE] - rest_v, k * (base[:, I_VOLTAGE] - rest_v))
    # a calm recent stretch after a hard one: the factor is capped
    calm = raw.copy()
    calm[-120:, I_ACCEL] *= 0.05
    assert build_scenario("aggressive", calm, 120, s).aggressive_factor == s.aggressive_max


def test_heat_average_window_and_replays():
    raw = _history()
    s = ScenarioSettings(heat_window_s=300, replay_stride_s=60, heat_same_mode=False)
    sc = build_scenario("heat-average", raw, 120, s)
    assert sc.mean_heat_window_s == 300
    assert replay_ends(300, 120, 60) == [0, 60, 120, 180]
    assert sc.members.shape[0] == 4
    # the oldest replay starts at now - 300 s: the members cover exactly the window
    np.testing.assert_array_equal(sc.members[-1][:, I_CURRENT], raw[-300:-180, I_CURRENT])
    np.testing.assert_array_equal(sc.members[0][:, I_CURRENT], raw[-120:, I_CURRENT])


def test_oracle_and_unknown():
    raw = _history()
    fut = _history(120)
    sc = build_scenario("oracle", raw, 120, oracle=fut)
    np.testing.assert_array_equal(sc.members[0], fut)
    with pytest.raises(ScenarioError, match="true future"):
        build_scenario("oracle", raw, 120)
    with pytest.raises(ScenarioError, match="must be"):
        build_scenario("oracle", raw, 120, oracle=fut[:10])
    with pytest.raises(ScenarioError, match="unknown scenario"):
        build_scenario("sunny", raw, 120)


def test_the_present_mode_selects_the_heat_ticks():
    raw = _history()
    raw[400:550, I_CURRENT] = -200.0  # a terminus charge: standing, negative current
    raw[400:550, 2] = 0.0
    s = ScenarioSettings()
    c = charging(raw, s)
    assert c[400:550].all() and c.sum() == 150
    driving = same_mode_mask(raw[-200:], s)  # now driving: the charge's ticks are left out
    np.testing.assert_array_equal(driving, ~c[-200:])
    on_charger = same_mode_mask(raw[:520][-200:], s)  # now charging: only the charge's
    np.testing.assert_array_equal(on_charger, c[:520][-200:])
    sc = build_scenario("heat-average", raw, 120, s)
    assert (
        sc.mean_heat_window_s == 200 and sc.heat_mask is not None and sc.heat_mask.sum() == 200 - 50
    )
    regen = raw[:300].copy()  # a negative current while moving is regeneration, not a charge
    regen[-10:, I_CURRENT] = -50.0
    assert not charging(regen, s).any()
