"""The low-rate pseudo-OCV test, as a current schedule.

From a rested full charge: a short rest, a constant-current discharge at `c_rate` (C/20 by
default) down to `soc_min`, a rest, and a charge at the same rate back to full. At such a
low rate the overpotential is small and, to first order, equal and opposite on discharge
and charge, so the mean of the two voltages at one SOC is the OCV there. The schedule is
charge-based (not voltage cut-off based) so that packtherm's TECM and the physics cell run
exactly the same experiment. Discharge current is positive.
"""

from __future__ import annotations

from dataclasses import dataclass

from .schedule import Segment


@dataclass(frozen=True)
class OcvTestProtocol:
    """Protocol settings: C-rate of both sweeps, lowest SOC reached, rests in s."""

    c_rate: float = 0.05
    soc_min: float = 0.01
    initial_rest_s: float = 600.0
    rest_s: float = 3600.0

    def __post_init__(self) -> None:
        if not 0.001 <= self.c_rate <= 1.0:
            raise ValueError(f"c_rate must be within 0.001..1, got {self.c_rate!r}")
        if not 0.0 <= self.soc_min < 0.5:
            raise ValueError(f"soc_min must be within 0..0.5, got {self.soc_min!r}")

    def segments(self, capacity_ah: float) -> list[Segment]:
        """Rest, discharge to `soc_min`, rest, charge back to SOC 1."""
        sweep_s = (1.0 - self.soc_min) * 3600.0 / self.c_rate
        current = self.c_rate * capacity_ah
        return [
            Segment(self.initial_rest_s, 0.0, "rest"),
            Segment(sweep_s, current, "ocv_discharge", self.c_rate),
            Segment(self.rest_s, 0.0, "rest"),
            Segment(sweep_s, -current, "ocv_charge", self.c_rate),
        ]
