"""The streaming style tracker against the batch window statistics on the same drive."""

import math

import numpy as np
import pytest

from packtherm.models.style.features import CAR, aggressive_mask, style_of, window_style
from packtherm.models.style.tracker import StyleTracker


def _accel(n, seed=5):
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, 0.8, n)
    a[rng.random(n) < 0.05] *= 3.0  # a few hard pulls and stops
    return a


@pytest.mark.parametrize("tick_s, thresholds", [(1.0, None), (0.5, CAR)])
def test_tracker_equals_batch_windows_at_every_tick(tick_s, thresholds):
    a = _accel(1700)  # past 10 min at 1 Hz, so samples leave both windows
    t = np.arange(a.size) * tick_s
    kwargs = {"thresholds": thresholds} if thresholds else {}
    tracker = StyleTracker(tick_s=tick_s, **kwargs)
    batch = [window_style(t, a, w, thresholds or tracker.thresholds) for w in (60.0, 600.0)]
    for i, x in enumerate(a):
        tracker.update(float(x))
        state = tracker.snapshot()
        assert state.label == style_of(x, tracker.thresholds)
        for (share, mean_abs), win in zip(batch, state.windows, strict=True):
            assert win.samples == min(i + 1, round(win.window_s / tick_s))
            assert win.aggressive_share == pytest.approx(share[i], abs=1e-12)
            assert win.mean_abs_accel_mps2 == pytest.approx(mean_abs[i], abs=1e-6)


def test_invalid_ticks_hold_a_slot_but_do_not_count():
    a = _accel(900)
    a[100:180] = np.nan  # a stale signal for 80 s
    a[400] = np.inf
    tracker = StyleTracker()
    for i, x in enumerate(a):
        tracker.update(float(x))
        for win in tracker.snapshot().windows:
            n = round(win.window_s)
            recent = a[max(0, i + 1 - n) : i + 1]
            valid = recent[np.isfinite(recent)]
            assert win.samples == valid.size
            if valid.size:
                assert win.aggressive_share == pytest.approx(np.mean(aggressive_mask(valid)))
                assert win.mean_abs_accel_mps2 == pytest.approx(np.abs(valid).mean(), abs=1e-6)
            else:  # the whole 60 s window is stale
                assert win.aggressive_share is None and win.mean_abs_accel_mps2 is None
        assert (tracker.label is None) == (not math.isfinite(x))


def test_only_the_window_matters_and_sums_do_not_drift():
    old, recent = _accel(20000, seed=1), _accel(600, seed=2)
    long_run, fresh = StyleTracker(), StyleTracker()
    for x in old:
        long_run.update(float(x))
    for x in recent:
        long_run.update(float(x))
        fresh.update(float(x))
    assert long_run.snapshot() == fresh.snapshot()  # exact: integer running sums
    for _ in range(600):
        long_run.update(0.0)
    win = long_run.snapshot().windows[1]
    assert (win.aggressive_share, win.mean_abs_accel_mps2) == (0.0, 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"tick_s": 0.0}, "tick"),
        ({"windows_s": ()}, "at least one window"),
        ({"windows_s": (0.2,)}, "shorter than one tick"),
        ({"resolution_mps2": -1.0}, "resolution"),
    ],
)
def test_bad_configuration_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StyleTracker(**kwargs)
