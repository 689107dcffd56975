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
independent physics reference, so both describe one experiment.
"""

from __future__ import annotations

from dataclasses import dataclass

from .schedule import Segment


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
                    pulses.append(Segment(self.pulse_s, -rate * one_c, "pulse_charge", rate))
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
