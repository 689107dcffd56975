"""Parameterisations of the physics reference cell: the same LFP/graphite chemistry as
built by different lots, suppliers or designs, for testing on a cell the cell file was not
identified on.

A cell file identified from one parameterisation's HPPC is never that cell: the TECM's 2-RC
form cannot hold every electrode's dynamics, and a heat capacity taken from the data sheet
(`packtherm identify --base`) is not the one measured. The estimator's figures are
therefore measured on these variants, each identified from its own HPPC, and on the
bundled cell as a wrong cell for them (docs/estimator.md). Each variant is data with its
reason: factors on `parameters`' base values (1: unchanged). `base` is the reference cell
itself, and leaves its parameter values (and its cache keys) exactly as they were.

The ranges follow what differs between published LFP/graphite parameterisations and
between cells of one chemistry: solid diffusivities over an order of magnitude (Prada 2013
5.9e-18, the BPX 18650 example ~1e-17 m2/s for LFP; graphite 3e-15 to 3.3e-14), exchange
currents by a factor of two, the entropic coefficient by +-30 % (Gerver & Meyers 2011 and
the BPX table differ by about that much on the plateau), the heat capacity by a few % (cans
and tabs of another design; a data sheet's m c is seldom better than that).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class Physics:
    """Factors on the base parameter set's values (1: unchanged) and why."""

    name: str
    reason: str
    graphite_diffusivity: float = 1.0
    lfp_diffusivity: float = 1.0
    graphite_exchange_current: float = 1.0
    lfp_exchange_current: float = 1.0
    electrolyte_transport: float = 1.0  # conductivity and diffusivity alike
    entropic: float = 1.0  # both electrodes' dU/dT
    heat_capacity: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("name", "reason"):
                continue
            v = getattr(self, f.name)
            if not (isinstance(v, float | int) and math.isfinite(v) and v > 0):
                raise ValueError(f"physics {self.name!r}: {f.name} must be > 0, got {v!r}")

    @property
    def is_base(self) -> bool:
        return all(v == 1.0 for v in self.factors().values())

    def factors(self) -> dict[str, float]:
        """The factors alone (what keys the cache, beside the name)."""
        return {k: float(v) for k, v in asdict(self).items() if k not in ("name", "reason")}


BASE = "base"
PHYSICS: dict[str, Physics] = {
    p.name: p
    for p in (
        Physics(BASE, "the reference cell of `parameters`: Prada 2013 LFP scaled to Table 1"),
        Physics(
            "slow-kinetics",
            "another lot with larger particles and a thinner coating: solid diffusion and "
            "charge transfer 25-30 % slower (more polarisation and irreversible heat; at half "
            "the diffusivity the HPPC's end of charge at 15 degC passes 4 V), a stronger "
            "entropic heat, a heavier can",
            graphite_diffusivity=0.7,
            lfp_diffusivity=0.7,
            graphite_exchange_current=0.75,
            lfp_exchange_current=0.7,
            entropic=1.3,
            heat_capacity=1.04,
        ),
        Physics(
            "fast-kinetics",
            "a power-optimised design: finer particles, faster solid diffusion and charge "
            "transfer (less irreversible heat), a weaker entropic heat, a lighter can",
            graphite_diffusivity=1.5,
            lfp_diffusivity=2.0,
            graphite_exchange_current=1.3,
            lfp_exchange_current=1.6,
            entropic=0.7,
            heat_capacity=0.97,
        ),
        Physics(
            "lean-electrolyte",
            "less electrolyte and a denser separator: ionic transport 20 % slower, slower LFP "
            "diffusion, a faster graphite but a weaker LFP reaction, the entropic heat 30 % "
            "weaker; test only (never tuned on)",
            graphite_diffusivity=1.4,
            lfp_diffusivity=0.7,
            graphite_exchange_current=1.2,
            lfp_exchange_current=0.75,
            electrolyte_transport=0.8,
            entropic=0.7,
            heat_capacity=1.025,
        ),
    )
}


def physics_named(name: str | Physics) -> Physics:
    """The named parameterisation (a `Physics` passes through); ValueError naming the known."""
    if isinstance(name, Physics):
        return name
    try:
        return PHYSICS[name]
    except KeyError:
        raise ValueError(f"unknown physics {name!r}: one of {', '.join(PHYSICS)}") from None
