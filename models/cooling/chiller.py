"""A battery chiller for an electric city bus: compressor, coolant loop lag, min on/off times.

Size (the defaults of `ChillerSpec`): 12 m e-bus battery thermal-management units (the
refrigerant-to-coolant chillers of roof HVAC/BTMS suppliers such as Thermo King, Valeo,
Webasto, Eberspaecher, Konvekta) are sold with a battery cooling capacity of about 5-10 kW;
their vapour-compression cycle runs at a COP of about 2.5-3 at 35-45 degC ambient (the
bundled city bus's vehicle file uses 2.5, `deploy/vehicles/city-bus-160s5p.yaml`). So: 8 kW
cooling at most, COP 2.5 (3.2 kW electric at full output), a least stable output of 1 kW
(a compressor does not run stably much below an eighth of its rating). The coolant loop
(glycol, plates, pipes) puts a first-order lag of ~60-120 s between the compressor's output
and the heat leaving the cells: 90 s. A compressor is protected by minimum on and off times
(60 s each; short-cycling wears it).

The model, per step of dt (the command held over it):
- on/off: a positive command switches it on, zero off, each only once the present state
  has been held its minimum time;
- output (cooling at the evaporator, W) = clip(command, min, max) while on, 0 while off;
  electric power = output / COP;
- delivered (heat out of the pack, W) follows the output with time constant tau, exactly
  over the step: d(t) = out + (d0 - out) e^(-t/tau); the step's mean is returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class ChillerSpecError(ValueError):
    """Invalid chiller settings; the message names the field."""


@dataclass(frozen=True)
class ChillerSpec:
    max_cooling_w: float = 8000.0
    min_cooling_w: float = 1000.0
    cop: float = 2.5
    coolant_tau_s: float = 90.0
    min_on_s: float = 60.0
    min_off_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("max_cooling_w", "cop"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ChillerSpecError(f"{name}: must be a finite number > 0, got {v!r}")
        for name in ("min_cooling_w", "coolant_tau_s", "min_on_s", "min_off_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ChillerSpecError(f"{name}: must be a finite number >= 0, got {v!r}")
        if self.min_cooling_w > self.max_cooling_w:
            raise ChillerSpecError(
                f"min_cooling_w: must not exceed max_cooling_w ({self.max_cooling_w:g} W), "
                f"got {self.min_cooling_w:g}"
            )


class Chiller:
    """The chiller's state: on/off and since when, the coolant's delivered power, energy."""

    def __init__(self, spec: ChillerSpec) -> None:
        self.spec = spec
        self.on = False
        self.held_s = math.inf  # time in the present on/off state (off since ever)
        self.output_w = 0.0
        self.delivered_w = 0.0  # heat leaving the pack through the coolant now
        self.electric_j = 0.0
        self.switches = 0

    def step(self, command_w: float, dt_s: float) -> float:
        """Hold `command_w` (cooling asked, W; <= 0 or NaN: off) for dt_s; returns the mean
        heat the coolant took out of the pack over the step (W)."""
        s = self.spec
        want = command_w == command_w and command_w > 0.0
        if want != self.on and self.held_s >= (s.min_on_s if self.on else s.min_off_s):
            self.on, self.held_s = want, 0.0
            self.switches += 1
        if self.on:
            asked = command_w if want else 0.0
            self.output_w = min(max(asked, s.min_cooling_w), s.max_cooling_w)
        else:
            self.output_w = 0.0
        out, d0 = self.output_w, self.delivered_w
        if s.coolant_tau_s > 0.0:
            e1 = -math.expm1(-dt_s / s.coolant_tau_s)  # 1 - e^(-dt/tau)
            self.delivered_w = out + (d0 - out) * (1.0 - e1)
            mean = out + (d0 - out) * s.coolant_tau_s / dt_s * e1
        else:
            self.delivered_w = mean = out
        self.electric_j += out / s.cop * dt_s
        self.held_s += dt_s
        return mean

    @property
    def electric_w(self) -> float:
        return self.output_w / self.spec.cop
