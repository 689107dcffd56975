"""Whether a saved state is resumed: decided at the run's first tick, on the frames' clock.

A state records the time of its last tick on the frames' clock (a log's own time in a
replay, the bus's timestamps live). It is resumed only if this run's first tick comes
after it, and no more than `max_age_s` after it:

- a first value before the saved tick means the state is from this run's future:
  a log replayed again from its start, or a clock that went back; starting from it would
  publish a state the vehicle has not reached yet;
- a first tick long after it means the state is stale (the pack has moved on).

When it is resumed, the seconds between the saved tick and the first tick are the
downtime: the runner ticks them (the estimator predicts, the input history stays on the
1 Hz grid), and the sampler's windows continue the saved run's grid, so the payloads'
timestamps go on at whole seconds after the ones before the restart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from packtherm.service.onboard.sampler import PHASE_S


def when(t_unix_s: float) -> str:
    """A frames'-clock time for a log line (UTC, to the second)."""
    try:
        return datetime.fromtimestamp(t_unix_s, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    except (OverflowError, OSError, ValueError):
        return f"{t_unix_s:.0f} s"


@dataclass
class Resume:
    """A state found on start, waiting for the first tick's time (`settle`)."""

    state: dict[str, Any] | None  # None: nothing to resume (the reason says why)
    reason: str
    max_age_s: float
    settled: bool = False
    gap_s: int = 0  # seconds from the saved tick to the first tick, once resumed

    @property
    def tick_time_s(self) -> float:
        return float(self.state["tick_time_s"]) if self.state is not None else math.nan

    @property
    def resumed(self) -> bool:
        return self.settled and self.state is not None

    def settle(self, t_s: float) -> str:
        """Decide on the first value's (or tick's) time `t_s`; the reason, once."""
        if self.settled:
            return self.reason
        self.settled = True
        if self.state is None:
            return self.reason
        saved = self.tick_time_s
        gap = self._gap(t_s)
        if not t_s >= saved:
            self.reason = (
                f"not resumed: saved at {when(saved)} on the frames' clock, "
                f"{saved - t_s:.0f} s after this run's first tick at {when(t_s)} (a log "
                "replayed again, or the clock went back)"
            )
        elif gap > self.max_age_s:
            self.reason = (
                f"not resumed: stale (saved {gap} s before the first tick, "
                f"resumed up to {self.max_age_s:g} s)"
            )
        else:
            self.gap_s = gap
            self.reason = f"resumed (saved {gap} s before the first tick, at tick {self._tick()})"
            return self.reason
        self.state = None
        return self.reason

    def origin(self, t_s: float) -> float:
        """The sampler's first window: on the saved run's 1 Hz grid once resumed."""
        self.settle(t_s)
        if not self.resumed:
            return t_s
        return self.tick_time_s + self._gap(t_s)

    def _gap(self, t_s: float) -> int:
        """Whole seconds from the saved tick to the window holding `t_s` (at least one: a
        value within the saved window's phase margin joins the next one)."""
        return max(1, math.ceil(t_s - self.tick_time_s - PHASE_S)) if math.isfinite(t_s) else 0

    def _tick(self) -> int:
        assert self.state is not None
        return int(self.state.get("pipeline", {}).get("tick", 0))
