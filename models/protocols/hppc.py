"""The HPPC test protocol of packtherm (paper section 2.1), as a current schedule.

Per ambient temperature: a minute at rest, the end of the full charge (the last 1 % SOC at
C/10, logged) and an hour's rest, then for each SOC level 1.0, 0.9, ... 0.1:
discharge and charge pulses at 0.5C, 1C, 2C, 3C (10 s pulse, 40 s rest after each), then
(except after the last level) a discharge at 1C to the next level and a rest long enough
for the slow RC branch to relax. At SOC 1.0 the charge pulses are left out: they would push the
cell past its upper cut-off, as a lab would not do. Discharge current is positive.

The logged end of charge gives the first level what every other level has, a relaxation
from a known current: without it the slow branch at SOC 1.0 (R2, tau2) cannot be told
apart from the pulses' early ramp and has to be borrowed from the level below.

The same schedule drives packtherm's own TECM (for identification round trips) and the
independent physics reference, so both describe one experiment. Other labs' protocols
(other pulse currents, durations and rests, charge pulses at a fraction of the discharge
current, other SOC steps, a log that opens with the rested full cell, faster logging) are
settings of the same dataclass; `hppc_variants` names a handful of them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from .schedule import Segment, sample_schedule

# settings added after the reference cache was keyed by repr(HppcProtocol()): left out of
# `cache_repr` while at their defaults, so today's protocol keeps its cache key
_LATER_FIELDS = ("charge_rate_fraction", "sample_s")


@dataclass(frozen=True)
class HppcProtocol:
    """Protocol settings; the defaults are the paper's (section 2.1)."""

    c_rates: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0)
    soc_levels: tuple[float, ...] = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)
    pulse_s: float = 10.0
    pulse_rest_s: float = 40.0
    soc_step_c_rate: float = 1.0
    start_rest_s: float = 60.0  # the rested cell before the logged end of charge
    top_charge_soc: float = 0.01  # logged end of the full charge
    top_charge_c_rate: float = 0.1
    initial_rest_s: float = 3600.0  # after that charge: the first level's relaxation
    relax_s: float = 3600.0  # >= 5 tau2 for tau2 up to ~700 s
    charge_rate_fraction: float = 1.0  # charge pulse current / discharge pulse current
    sample_s: float = 1.0  # logging period (0.1: 10 Hz)

    def __post_init__(self) -> None:
        levels = self.soc_levels
        if not levels or any(b >= a for a, b in itertools.pairwise(levels)):
            raise ValueError(f"soc_levels must fall strictly, got {levels!r}")
        if not (levels[-1] > 0.0 and levels[0] <= 1.0):
            raise ValueError(f"soc_levels must lie within (0, 1], got {levels!r}")
        if not self.c_rates or min(self.c_rates) <= 0:
            raise ValueError(f"c_rates must be positive, got {self.c_rates!r}")
        for name in ("pulse_s", "pulse_rest_s", "soc_step_c_rate", "relax_s", "sample_s",
                     "top_charge_c_rate"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0.0 < self.charge_rate_fraction <= 2.0:
            raise ValueError(
                f"charge_rate_fraction must be within (0, 2], got {self.charge_rate_fraction!r}"
            )

    def cache_repr(self) -> str:
        """The repr that keys the reference cache: settings added later are left out while
        at their defaults, so a protocol's key does not change when the dataclass grows."""
        default = HppcProtocol.__dataclass_fields__
        parts = [
            f"{f.name}={getattr(self, f.name)!r}"
            for f in fields(self)
            if f.name not in _LATER_FIELDS or getattr(self, f.name) != default[f.name].default
        ]
        return f"HppcProtocol({', '.join(parts)})"

    def sample(
        self, capacity_ah: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        """The schedule sampled at the protocol's logging period (`sample_schedule`)."""
        return sample_schedule(self.segments(capacity_ah), self.sample_s)

    @property
    def start_soc(self) -> float:
        """SOC of the rested cell at the schedule's start (before the end of charge)."""
        return self.soc_levels[0] - self.top_charge_soc

    def segments(self, capacity_ah: float) -> list[Segment]:
        """The whole schedule for a cell of `capacity_ah`."""
        one_c = capacity_ah  # A
        segs = [Segment(self.start_rest_s, 0.0, "rest")]  # the log opens at rest
        if self.top_charge_soc > 0:
            rate = self.top_charge_c_rate
            duration = self.top_charge_soc * 3600.0 / rate
            segs.append(Segment(duration, -rate * one_c, "charge", rate))
        segs.append(Segment(self.initial_rest_s, 0.0, "rest"))
        for n, level in enumerate(self.soc_levels):
            pulses = []
            for rate in self.c_rates:
                pulses.append(Segment(self.pulse_s, rate * one_c, "pulse_discharge", rate))
                pulses.append(Segment(self.pulse_rest_s, 0.0, "rest"))
                if level < 1.0:
                    charge = rate * self.charge_rate_fraction
                    pulses.append(Segment(self.pulse_s, -charge * one_c, "pulse_charge", charge))
                    pulses.append(Segment(self.pulse_rest_s, 0.0, "rest"))
            segs += pulses
            if n + 1 < len(self.soc_levels):
                # to the next nominal level, counting the charge the pulses removed (the
                # discharge-only pulses at SOC 1.0), as a lab counts amp-hours
                pulse_soc = sum(p.current_a * p.duration_s for p in pulses) / (3600.0 * one_c)
                step_soc = level - self.soc_levels[n + 1] - pulse_soc
                duration = step_soc * 3600.0 / self.soc_step_c_rate
                current = self.soc_step_c_rate * one_c
                segs.append(Segment(duration, current, "soc_step", self.soc_step_c_rate))
                segs.append(Segment(self.relax_s, 0.0, "rest"))
        return segs
