"""What a level fit reads and gives: the log's arrays, the settings, each pulse's and each
level's identified values (`level_fit` fits them; `level_setup` builds the problem,
`level_diagnostics` judges the result).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

VANISHED_R2_FRACTION = 0.01  # R2 below this fraction of R0: the slow branch is absent
VANISHED_R1_FRACTION = 1e-3  # R1 below this fraction of R0: the fast branch is absent
CURVATURE_SOC = 0.025  # pulses moving SOC further from s0 add the OCV's curvature there


class LogArrays(NamedTuple):
    """An HPPC log's arrays as the fit uses them (SOC as a fraction)."""

    t: NDArray[np.float64]
    i: NDArray[np.float64]
    v: NDArray[np.float64]
    soc: NDArray[np.float64]
    temp_c: NDArray[np.float64]


@dataclass(frozen=True)
class FitSettings:
    """Bounds and acceptance thresholds of the pulse fits."""

    pulse_max_s: float = 120.0
    tau1_min_s: float = 0.1
    tau_ratio_min: float = 3.0  # tau2 >= 3 tau1 in the relaxation pre-fit
    default_split_s: float = 60.0  # tau1 < split < tau2 when no relaxation shows it
    tau2_max_relax_fraction: float = 1.0 / 3.0
    tau2_max_s: float = 3000.0
    r_max_ohm: float = 1.0
    min_r_squared: float = 0.999
    relax_samples: int = 80


@dataclass
class PulseFit:
    """Identified values of one pulse and the quality of its fit."""

    index: int  # row of the pulse's first sample in the log (0-based data row)
    current_a: float
    soc: float  # mean SOC over the pulse (RC parameters)
    soc_r0: float  # mean SOC of the two edges (R0)
    temp_c: float  # mean over the pulse (RC parameters)
    temp_r0_c: float  # mean temperature of the two edges (R0)
    r0_ohm: float  # mean of the two edges
    r0_start_ohm: float  # from the step at the pulse start (rested surface)
    r0_end_ohm: float  # from the step at the pulse end (surface after the pulse)
    r1_ohm: float = math.nan
    r2_ohm: float = math.nan
    c1_f: float = math.nan
    c2_f: float = math.nan
    tau1_s: float = math.nan
    tau2_s: float = math.nan
    rmse_v: float = math.nan
    r_squared: float = math.nan
    slow_branch_vanished: bool = False  # R2 negligible (< 1 % of R0): C2 meaningless
    problems: list[str] = field(default_factory=list)  # why the pulse failed
    notes: list[str] = field(default_factory=list)  # active constraints, not failures

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def fast_branch_vanished(self) -> bool:
        """R1 negligible (< 0.1 % of R0, e.g. at its lower bound): C1 = tau1 / R1 is then
        meaningless (1e8 F at the bound) and must not steer the C1 table."""
        return bool(self.r1_ohm < VANISHED_R1_FRACTION * self.r0_ohm)


@dataclass
class LevelFit:
    """Fit of one level: rested OCV and the pulses."""

    soc0: float
    temp_c: float
    ocv0_v: float
    tau1_rest_s: float
    tau2_rest_s: float
    r2_rest_ohm: float  # tau2_rest / C2
    tau_split_s: float  # the bound between the fast and the slow branch
    u_end_v: tuple[float, float]  # RC voltages at the level's last sample
    end_index: int
    rmse_v: float
    pulses: list[PulseFit]
    k_below_v: float = 0.0  # local OCV slope below soc0 (V per unit SOC)
    k_above_v: float = 0.0
    q_below_v: float = 0.0  # and curvature (V per unit SOC^2), where the pulses reach far
    q_above_v: float = 0.0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def ocv_near(self, soc: float) -> float:
        """The level's local OCV model at `soc` (meaningful within its pulses' SOC range)."""
        ds = soc - self.soc0
        below, above = min(ds, 0.0), max(ds, 0.0)
        return (
            self.ocv0_v + self.k_below_v * below + self.k_above_v * above
            + self.q_below_v * below**2 + self.q_above_v * above**2
        )  # fmt: skip


@dataclass(frozen=True)
class HeldSlowBranch:
    """A slow branch taken from a neighbouring level (for a level whose rest before the
    pulses is flat, or does not describe them): the pulses' early ramp alone would set C2."""

    tau2_s: float
    c2_f: float
    tau_split_s: float
