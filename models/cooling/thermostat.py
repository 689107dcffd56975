"""The thermostat a vehicle has today: full cooling from the CAN reading at the limit until it
reads `hysteresis_k` below it (the chiller's own minimum on/off times still apply)."""

from __future__ import annotations

from .loop import Observation


class Thermostat:
    """On at reading >= limit, off at reading <= limit - hysteresis, `power_w` while on."""

    name = "thermostat"

    def __init__(self, limit_c: float, power_w: float, hysteresis_k: float = 2.0) -> None:
        self.limit_c, self.power_w, self.hysteresis_k = limit_c, power_w, hysteresis_k
        self.on = False

    def command_w(self, obs: Observation) -> float:
        r = obs.temp_reading_c
        if r == r:  # a stale reading keeps the state
            if not self.on and r >= self.limit_c:
                self.on = True
            elif self.on and r <= self.limit_c - self.hysteresis_k:
                self.on = False
        return self.power_w if self.on else 0.0
