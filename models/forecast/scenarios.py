"""Input scenarios: what the next two minutes' inputs are assumed to be.

Onboard the future inputs are unknown, and a forecast is only as good as its guess of the
coming heat. Each scenario turns the recent history into one or more future raw blocks
(`members`, (M, H, len(CHANNELS))); a forecast on several members is their mean.

- `recent`: the last H seconds of inputs replayed.
- `hold`: the last tick held for H seconds (shown to be a bad guess: a launch peak held
  for two minutes; kept because it is the obvious one).
- `aggressive`: the recent replay with acceleration, pedal, current and the current's
  voltage drop scaled up to the driver's aggressive envelope: the largest mean |a| of the
  live style tracker's windows (60 s, 10 min), plus `aggressive_margin`, over the replay's
  own mean |a|; the factor stays within 1 .. `aggressive_max`. A stress case for
  pre-cooling, not a best guess.
- `heat-average` (packtherm's own): the load of the last `heat_window_s` seconds (200)
  on average, counting only the ticks of the present mode (`heat_same_mode`): while the
  bus stands on a charger (negative current below 1 km/h) the charge's heat, while it
  drives the driving heat. Models with a heat rate (the heat-form NARX, TECM-forward)
  hold the mean heat rate of those ticks, estimated by the model itself from the logged
  inputs (`mean_heat_window_s`, `heat_mask`); a model without one (the temperature-form
  NARX) runs on replays of the window's successive H-s stretches (`members`) and averages
  them. Why: over two minutes the temperature depends on the heat's mean far more than on
  its timing, and a few minutes' mean is a steadier guess of it than any one replayed
  stretch; a terminus charge (2C for five minutes) heats at a rate unlike driving, and
  mixing the two mis-predicts both the charge and the first minutes after it. On the
  validation drives a 200 s window of the present mode measured best of 90-900 s, with
  and without the mode (docs/forecast.md).
- `oracle`: the true future inputs, for evaluation only.

Every replay continues SOC from its present value (the replayed SOC changes are added)
and holds the ambient at its present value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from packtherm.models.style.tracker import StyleState

from .channels import (
    CHANNELS,
    I_ACCEL,
    I_AMBIENT,
    I_CURRENT,
    I_PEDAL,
    I_SOC,
    I_SPEED,
    I_VOLTAGE,
)

SCENARIOS = ("recent", "hold", "aggressive", "heat-average", "oracle")
ONBOARD_SCENARIOS = SCENARIOS[:-1]


class ScenarioError(ValueError):
    """A scenario cannot be built (unknown name, missing oracle inputs, no history)."""


@dataclass(frozen=True)
class ScenarioSettings:
    """Tunable scenario constants (defaults: the values the evaluation selected)."""

    heat_window_s: int = 200
    heat_same_mode: bool = True  # heat-average over the ticks of the present mode only
    charge_speed_kmh: float = 1.0  # below this speed a negative current is a charger's
    replay_stride_s: int = 60
    aggressive_margin: float = 0.2
    aggressive_max: float = 2.0
    style_windows_s: tuple[int, ...] = (60, 600)

    def history_needed(self, horizon_s: int, scenario: str | None = None) -> int:
        """Ticks of history the scenarios read (`scenario`: that one only)."""
        if scenario in ("recent", "hold", "oracle"):
            return horizon_s
        if scenario == "heat-average":
            return max(self.heat_window_s, horizon_s)
        return max(self.heat_window_s, horizon_s, *self.style_windows_s)


@dataclass(frozen=True)
class ScenarioInputs:
    """A scenario's future: raw blocks, and for heat models the heat window, if any."""

    name: str
    members: NDArray[np.float64]  # (M, H, len(CHANNELS))
    mean_heat_window_s: int | None = None
    aggressive_factor: float | None = None
    heat_mask: NDArray[np.bool_] | None = None  # which of the window's last ticks count


def build_scenario(
    name: str,
    raw: NDArray[np.float64],
    horizon_s: int,
    settings: ScenarioSettings = ScenarioSettings(),
    style: StyleState | None = None,
    oracle: NDArray[np.float64] | None = None,
    replays: bool = True,
) -> ScenarioInputs:
    """The future of scenario `name` after a raw history block (n, len(CHANNELS)), oldest first.

    `style` is the live style tracker's snapshot (for `aggressive`; without it the same
    window statistics are taken from the history); `oracle` the true future raw block.
    `replays=False` leaves out heat-average's replayed members (shape (0, H, ...)), for a
    forecaster that only holds the window's mean heat.
    """
    raw = np.asarray(raw, dtype=float)
    if raw.ndim != 2 or raw.shape[1] != len(CHANNELS) or not len(raw):
        raise ScenarioError(f"history block must be (n >= 1, {len(CHANNELS)}), got {raw.shape}")
    h = int(horizon_s)
    if name == "recent":
        return ScenarioInputs(name, replay(raw, h, 0)[None])
    if name == "hold":
        return ScenarioInputs(name, np.repeat(raw[-1:], h, axis=0)[None])
    if name == "aggressive":
        k = aggressive_factor(raw, h, settings, style)
        return ScenarioInputs(name, scale_load(replay(raw, h, 0), raw, k)[None], None, k)
    if name == "heat-average":
        w = settings.heat_window_s
        ends = replay_ends(w, h, settings.replay_stride_s) if replays else []
        members = (
            np.stack([replay(raw, h, e) for e in ends]) if ends else np.empty((0, h, raw.shape[1]))
        )
        mask = same_mode_mask(raw[-w:], settings) if settings.heat_same_mode else None
        return ScenarioInputs(name, members, w, heat_mask=mask)
    if name == "oracle":
        if oracle is None:
            raise ScenarioError("the oracle scenario needs the true future inputs")
        fut = np.asarray(oracle, dtype=float)
        if fut.shape != (h, len(CHANNELS)):
            raise ScenarioError(f"oracle inputs must be ({h}, {len(CHANNELS)}), got {fut.shape}")
        return ScenarioInputs(name, fut[None])
    raise ScenarioError(f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})")


def replay_ends(window_s: int, horizon_s: int, stride_s: int) -> list[int]:
    """How far back each replayed H-s stretch of a window ends (0 = now), evenly spaced."""
    span = max(0, window_s - horizon_s)
    m = max(1, round(span / stride_s) + 1)
    return sorted({round(j * span / max(1, m - 1)) for j in range(m)})


def replay(raw: NDArray[np.float64], horizon_s: int, end_back: int) -> NDArray[np.float64]:
    """The H ticks of history ending `end_back` ticks before now, as the next H ticks.

    A history shorter than that is cycled. SOC continues from now by the replayed
    changes; ambient is held at now.
    """
    n = len(raw)
    end = max(1, n - end_back)  # exclusive end index of the replayed stretch
    start = end - horizon_s
    if start >= 1:  # the usual case, by slices (the same values as the index arrays below)
        fut = raw[start:end].copy()
        steps = raw[start:end, I_SOC] - raw[start - 1 : end - 1, I_SOC]
    else:
        idx = np.arange(start, end)
        if start < 0:
            avail = np.arange(0, end)
            idx = avail[np.arange(horizon_s) % len(avail)]
        fut = raw[idx].copy()
        steps = raw[idx, I_SOC] - raw[np.maximum(idx - 1, 0), I_SOC]
    fut[:, I_SOC] = raw[-1, I_SOC] + steps.cumsum()
    fut[:, I_AMBIENT] = raw[-1, I_AMBIENT]
    return fut


def charging(raw: NDArray[np.float64], settings: ScenarioSettings) -> NDArray[np.bool_]:
    """Ticks on a charger: standing still with a negative (charging) current."""
    return (raw[:, I_SPEED] < settings.charge_speed_kmh) & (raw[:, I_CURRENT] < 0.0)


def same_mode_mask(raw: NDArray[np.float64], settings: ScenarioSettings) -> NDArray[np.bool_]:
    """The ticks of a window in the present mode (charging, or driving); all if none are."""
    c = charging(raw, settings)
    mask = c if c[-1] else ~c
    return mask if mask.any() else np.ones(len(raw), dtype=bool)


def mean_abs_accel(accel: NDArray[np.float64]) -> float:
    a = accel[np.isfinite(accel)]
    return float(np.mean(np.abs(a))) if a.size else 0.0


def aggressive_factor(
    raw: NDArray[np.float64],
    horizon_s: int,
    settings: ScenarioSettings,
    style: StyleState | None = None,
) -> float:
    """Load factor of the aggressive scenario (module docstring), within 1 .. aggressive_max."""
    if style is not None:
        env = [w.mean_abs_accel_mps2 for w in style.windows if w.mean_abs_accel_mps2 is not None]
    else:
        env = [mean_abs_accel(raw[-w:, I_ACCEL]) for w in settings.style_windows_s]
    recent = mean_abs_accel(raw[-horizon_s:, I_ACCEL])
    if not env or recent <= 1e-6:
        return 1.0
    k = max(env) / recent * (1.0 + settings.aggressive_margin)
    return float(min(settings.aggressive_max, max(1.0, k)))


def scale_load(
    future: NDArray[np.float64], raw: NDArray[np.float64], k: float
) -> NDArray[np.float64]:
    """Scale a future block's load by k: acceleration, pedal (<= 100 %), current, SOC change,
    and the voltage's departure from the history's least-loaded voltage (a rest voltage)."""
    out = future.copy()
    out[:, I_ACCEL] *= k
    out[:, I_PEDAL] = np.minimum(out[:, I_PEDAL] * k, 100.0)
    out[:, I_CURRENT] *= k
    rest_v = raw[int(np.argmin(np.abs(raw[:, I_CURRENT]))), I_VOLTAGE]
    out[:, I_VOLTAGE] = rest_v + k * (out[:, I_VOLTAGE] - rest_v)
    soc0 = raw[-1, I_SOC]
    out[:, I_SOC] = soc0 + k * (out[:, I_SOC] - soc0)
    return out
