"""Driving style per sample (paper Table 3) and the seven behaviour variables (Tables 4-7).

Style: a sample is *aggressive* when its longitudinal acceleration a >= +threshold or
a <= -threshold, otherwise *gentle* (Table 3, both bounds inclusive). The paper uses
1 m/s2 for buses (high centre of gravity) and notes 2 m/s2 as the usual car boundary:
`BUS` and `CAR` below.

The seven behaviour variables, in the paper's order (Table 10), over a set of samples.
Every sample weighs the same, so the logs are expected at a uniform rate (docs/architecture.md:
1 Hz); then a sample mean is a time mean.

- ``mean_speed_kmh``: mean speed over all samples, stops included.
- ``max_speed_kmh``: largest speed.
- ``mean_accel_mps2``: mean of the accelerations a > +dead band (the vehicle is
  speeding up); 0 if there is none.
- ``max_accel_mps2``: largest acceleration, floored at 0 (0 if it never speeds up).
- ``mean_decel_mps2``: mean of the accelerations a < -dead band, a negative number as in
  the paper's Table 6; 0 if there is none.
- ``max_decel_mps2``: most negative acceleration, capped at 0 (the paper's "max.
  deceleration", e.g. -2.72 m/s2).
- ``idle_ratio``: share of samples with speed < idle speed. The drive-log format has no
  ignition signal; a logger records only while the vehicle is on, so every logged
  sample counts as "engine on".

Acceleration is the log's ``accel_mps2`` column, not a derivative of speed.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FEATURE_NAMES = (
    "mean_speed_kmh",
    "max_speed_kmh",
    "mean_accel_mps2",
    "max_accel_mps2",
    "mean_decel_mps2",
    "max_decel_mps2",
    "idle_ratio",
)
# The paper's wording (Tables 4-7, 10), for reports.
FEATURE_TITLES = {
    "mean_speed_kmh": "Average speed/(km/h)",
    "max_speed_kmh": "Max. speed/(km/h)",
    "mean_accel_mps2": "Average acceleration/(m/s^2)",
    "max_accel_mps2": "Max. acceleration/(m/s^2)",
    "mean_decel_mps2": "Average deceleration/(m/s^2)",
    "max_decel_mps2": "Max. deceleration/(m/s^2)",
    "idle_ratio": "Idle ratio",
}

AGGRESSIVE = "aggressive"
GENTLE = "gentle"

Features = dict[str, float]


class FeatureError(ValueError):
    """Samples that the behaviour analysis cannot use; the message says which and why."""


@dataclass(frozen=True)
class StyleThresholds:
    """Table 3 bounds: aggressive when a >= accel_mps2 or a <= decel_mps2."""

    accel_mps2: float = 1.0
    decel_mps2: float = -1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.accel_mps2) and self.accel_mps2 > 0):
            raise FeatureError(f"accel threshold must be > 0 m/s2, got {self.accel_mps2!r}")
        if not (np.isfinite(self.decel_mps2) and self.decel_mps2 < 0):
            raise FeatureError(f"decel threshold must be < 0 m/s2, got {self.decel_mps2!r}")

    @classmethod
    def symmetric(cls, threshold_mps2: float) -> StyleThresholds:
        return cls(threshold_mps2, -threshold_mps2)


BUS = StyleThresholds(1.0, -1.0)
CAR = StyleThresholds(2.0, -2.0)


@dataclass(frozen=True)
class FeatureSettings:
    """Dead band for "accelerating"/"decelerating" and the idle speed of the definitions."""

    dead_band_mps2: float = 0.1
    idle_speed_kmh: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dead_band_mps2) and self.dead_band_mps2 >= 0):
            raise FeatureError(f"dead band must be >= 0 m/s2, got {self.dead_band_mps2!r}")
        if not (np.isfinite(self.idle_speed_kmh) and self.idle_speed_kmh > 0):
            raise FeatureError(f"idle speed must be > 0 km/h, got {self.idle_speed_kmh!r}")


def aggressive_mask(accel_mps2: ArrayLike, thresholds: StyleThresholds = BUS) -> NDArray[np.bool_]:
    """Per-sample style label: True = aggressive, False = gentle (Table 3)."""
    a = np.asarray(accel_mps2, dtype=float)
    return (a >= thresholds.accel_mps2) | (a <= thresholds.decel_mps2)


def style_of(accel_mps2: float, thresholds: StyleThresholds = BUS) -> str:
    """The Table 3 label of one acceleration sample."""
    aggressive = accel_mps2 >= thresholds.accel_mps2 or accel_mps2 <= thresholds.decel_mps2
    return AGGRESSIVE if aggressive else GENTLE


def behaviour_features(
    speed_kmh: ArrayLike, accel_mps2: ArrayLike, settings: FeatureSettings = FeatureSettings()
) -> Features:
    """The seven variables (module docstring) over all the given samples."""
    v, a = _check_signals(speed_kmh, accel_mps2)
    up = a[a > settings.dead_band_mps2]
    down = a[a < -settings.dead_band_mps2]
    return {
        "mean_speed_kmh": float(v.mean()),
        "max_speed_kmh": float(v.max()),
        "mean_accel_mps2": float(up.mean()) if up.size else 0.0,
        "max_accel_mps2": max(0.0, float(a.max())),
        "mean_decel_mps2": float(down.mean()) if down.size else 0.0,
        "max_decel_mps2": min(0.0, float(a.min())),
        "idle_ratio": float(np.mean(v < settings.idle_speed_kmh)),
    }


def segment_features(
    speed_kmh: ArrayLike,
    accel_mps2: ArrayLike,
    segments: Sequence[Hashable] | NDArray,
    settings: FeatureSettings = FeatureSettings(),
) -> dict[Hashable, Features]:
    """Features per segment (district) label given per sample, in order of first appearance.

    A segment need not be contiguous: all its samples count, wherever they are.
    """
    v, a = _check_signals(speed_kmh, accel_mps2)
    labels = np.asarray(segments)
    if labels.shape != v.shape:
        raise FeatureError(f"segment labels: {labels.size} values for {v.size} samples")
    _, first = np.unique(labels, return_index=True)
    order = labels[np.sort(first)]
    return {_plain(s): behaviour_features(v[labels == s], a[labels == s], settings) for s in order}


def range_features(
    time_s: ArrayLike,
    speed_kmh: ArrayLike,
    accel_mps2: ArrayLike,
    ranges: Sequence[tuple[str, float, float]],
    settings: FeatureSettings = FeatureSettings(),
) -> dict[str, Features]:
    """Features per named time range (label, start_s, end_s), samples with start <= t < end."""
    t = _check_time(time_s)
    v, a = _check_signals(speed_kmh, accel_mps2)
    if t.shape != v.shape:
        raise FeatureError(f"time_s: {t.size} values for {v.size} samples")
    out: dict[str, Features] = {}
    for label, start, end in ranges:
        if not end > start:
            raise FeatureError(
                f"time range {label!r}: end {end!r} s is not after start {start!r} s"
            )
        sel = (t >= start) & (t < end)
        if not sel.any():
            raise FeatureError(f"time range {label!r} ({start:g}-{end:g} s) holds no samples")
        out[label] = behaviour_features(v[sel], a[sel], settings)
    return out


def window_features(
    time_s: ArrayLike,
    speed_kmh: ArrayLike,
    accel_mps2: ArrayLike,
    window_s: float,
    settings: FeatureSettings = FeatureSettings(),
) -> dict[str, NDArray[np.float64]]:
    """The seven variables over a trailing window (t_i - window_s, t_i] at every sample i.

    Same definitions as `behaviour_features`; early samples see a shorter window.
    """
    t, lo = _window_starts(time_s, window_s)
    v, a = _check_signals(speed_kmh, accel_mps2)
    if t.shape != v.shape:
        raise FeatureError(f"time_s: {t.size} values for {v.size} samples")
    hi = np.arange(t.size) + 1  # window = samples lo..hi-1
    up = a > settings.dead_band_mps2
    down = a < -settings.dead_band_mps2
    n_up, n_down = _window_sum(up, lo, hi), _window_sum(down, lo, hi)
    return {
        "mean_speed_kmh": _window_sum(v, lo, hi) / (hi - lo),
        "max_speed_kmh": _window_max(v, lo, hi),
        "mean_accel_mps2": _safe_ratio(_window_sum(np.where(up, a, 0.0), lo, hi), n_up),
        "max_accel_mps2": np.maximum(0.0, _window_max(a, lo, hi)),
        "mean_decel_mps2": _safe_ratio(_window_sum(np.where(down, a, 0.0), lo, hi), n_down),
        "max_decel_mps2": np.minimum(0.0, -_window_max(-a, lo, hi)),
        "idle_ratio": _window_sum(v < settings.idle_speed_kmh, lo, hi) / (hi - lo),
    }


def window_style(
    time_s: ArrayLike,
    accel_mps2: ArrayLike,
    window_s: float,
    thresholds: StyleThresholds = BUS,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Share of aggressive samples and mean |a| (m/s2) over (t_i - window_s, t_i] at each i.

    The batch counterpart of `packtherm.models.style.tracker.StyleTracker`.
    """
    t, lo = _window_starts(time_s, window_s)
    a = np.asarray(accel_mps2, dtype=float)
    if a.shape != t.shape or not np.all(np.isfinite(a)):
        raise FeatureError("accel_mps2: must be finite, one value per time sample")
    hi = np.arange(t.size) + 1
    n = hi - lo
    share = _window_sum(aggressive_mask(a, thresholds), lo, hi) / n
    return share, _window_sum(np.abs(a), lo, hi) / n


def _check_signals(speed_kmh: ArrayLike, accel_mps2: ArrayLike) -> tuple[NDArray, NDArray]:
    v = np.asarray(speed_kmh, dtype=float)
    a = np.asarray(accel_mps2, dtype=float)
    if v.ndim != 1 or v.shape != a.shape:
        raise FeatureError(f"speed_kmh {v.shape} and accel_mps2 {a.shape}: need equal 1-D arrays")
    if not v.size:
        raise FeatureError("no samples")
    for name, x in (("speed_kmh", v), ("accel_mps2", a)):
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise FeatureError(f"{name}: sample {bad[0]} is {x[bad[0]]!r}, not a finite number")
    if np.any(v < 0):
        k = int(np.argmax(v < 0))
        raise FeatureError(f"speed_kmh: sample {k} is negative ({v[k]!r})")
    return v, a


def _check_time(time_s: ArrayLike) -> NDArray[np.float64]:
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or not t.size or not np.all(np.isfinite(t)):
        raise FeatureError("time_s: need a non-empty 1-D array of finite times")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise FeatureError(f"time_s: sample {k} ({t[k]!r}) is not after the one before")
    return t


def _window_starts(time_s: ArrayLike, window_s: float) -> tuple[NDArray, NDArray[np.intp]]:
    if not (np.isfinite(window_s) and window_s > 0):
        raise FeatureError(f"window must be > 0 s, got {window_s!r}")
    t = _check_time(time_s)
    return t, np.searchsorted(t, t - window_s, side="right")


def _window_sum(x: NDArray, lo: NDArray, hi: NDArray) -> NDArray[np.float64]:
    c = np.concatenate(([0.0], np.cumsum(x, dtype=float)))
    return c[hi] - c[lo]


def _window_max(x: NDArray, lo: NDArray, hi: NDArray) -> NDArray[np.float64]:
    """max(x[lo:hi]) per window via a sparse table (O(n log w) for windows of <= w samples)."""
    table = [x.astype(float)]
    longest = int((hi - lo).max())
    while 2 ** len(table) <= longest:
        prev, half = table[-1], 2 ** (len(table) - 1)
        table.append(np.maximum(prev[:-half], prev[half:]))
    level = np.floor(np.log2(hi - lo)).astype(int)
    out = np.empty(lo.size)
    for k in np.unique(level):
        sel = level == k
        out[sel] = np.maximum(table[k][lo[sel]], table[k][hi[sel] - 2**k])
    return out


def _safe_ratio(num: NDArray, den: NDArray) -> NDArray[np.float64]:
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def _plain(label: Hashable) -> Hashable:
    """A numpy scalar label as the plain Python value (str/float/int)."""
    return label.item() if isinstance(label, np.generic) else label
