"""What a closed-loop run scores, and what each pre-cooling start was worth.

- `score`: kelvin-minutes above the limit (the integral of (T - limit)+ over the drive, in
  K min), the peak, the chiller's electric energy and its on/off switches.
- `judge_starts`: for each start of the compressor, whether a crossing was coming: the plant is run on from its true
  state at that moment with the true load and no new cooling (the coolant's heat removal
  decaying from what it was), for as long as that cooling ran and `horizon_s` more (a
  crossing the cooling itself prevented counts). If the pack reaches the limit then the
  start was due, with the true lead time until then; if not it was a false start, and the
  electric energy of the cooling it began (until the compressor next stopped) was spent
  on a crossing that never came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from packtherm.models.cell.tecm import Tecm
from packtherm.models.units import KELVIN

from .chiller import ChillerSpec
from .loop import CoolingCase, DriveLoad, Trace

J_PER_KWH = 3.6e6


@dataclass(frozen=True)
class Score:
    kelvin_minutes_above_limit: float
    peak_c: float
    chiller_energy_kwh: float  # electric
    switches: int
    seconds_above_limit: float
    end_c: float  # where the drive left the pack: energy not spent shows as a warmer end


def score(trace: Trace, limit_c: float) -> Score:
    """The run's figures against `limit_c` (module docstring)."""
    excess = np.maximum(trace.temp_c - limit_c, 0.0)
    dt = np.diff(trace.time_s)
    return Score(
        kelvin_minutes_above_limit=float(np.sum(excess[1:] * dt) / 60.0),
        peak_c=float(trace.temp_c.max()),
        chiller_energy_kwh=trace.electric_j / J_PER_KWH,
        switches=trace.switches,
        seconds_above_limit=float(np.sum(dt[excess[1:] > 0.0])),
        end_c=float(trace.temp_c[-1]),
    )


@dataclass(frozen=True)
class StartJudgement:
    time_s: float
    forecast_lead_s: float | None  # what the controller said (the advice's crossing_in_s
    # when it last asked for cooling after asking for none)
    came: bool  # a crossing within the horizon without this cooling
    true_lead_s: float | None  # seconds until it came
    energy_kwh: float  # electric energy of the cooling this start began


def cooling_starts(trace: Trace) -> list[int]:
    """Sample indices k at which the compressor started (its output over the tick k -> k+1,
    `output_w[k + 1]`, > 0 after none)."""
    on = trace.output_w > 0.0
    return [k for k in range(len(on) - 1) if on[k + 1] and not on[k]]


def judge_starts(
    tecm: Tecm,
    load: DriveLoad,
    case: CoolingCase,
    trace: Trace,
    chiller: ChillerSpec,
    horizon_s: int = 120,
    forecast_leads_s: dict[int, float | None] | None = None,
) -> list[StartJudgement]:
    """Each cooling start of `trace` judged against the true future (module docstring)."""
    out = []
    p, cells = tecm.pack.parallel, tecm.pack.cells
    amb_k = case.ambient_c + KELVIN
    limit_k = case.limit_c + KELVIN
    n = len(trace.time_s)
    for k in cooling_starts(trace):
        state, removal = trace.states[k], trace.delivered_w[k]
        energy_j, end = 0.0, k + 1
        while end < n and trace.output_w[end] > 0.0:
            energy_j += trace.electric_w[end] * float(trace.time_s[end] - trace.time_s[end - 1])
            end += 1
        true_lead = None
        for j in range(k, min(end + horizon_s, n - 1)):
            dt = float(load.time_s[j + 1] - load.time_s[j])
            if chiller.coolant_tau_s > 0:
                removal *= math.exp(-dt / chiller.coolant_tau_s)
            else:
                removal = 0.0
            i1 = load.current_a[j + 1] / p
            state = tecm.step(state, i1, dt, amb_k, removal_w=removal / cells).state
            if state.temp_k >= limit_k:
                true_lead = float(load.time_s[j + 1] - load.time_s[k])
                break
        energy = energy_j / J_PER_KWH
        asked = [j for j in (forecast_leads_s or {}) if j <= k]  # the request it answered
        lead = forecast_leads_s[max(asked)] if forecast_leads_s and asked else None
        out.append(
            StartJudgement(float(trace.time_s[k]), lead, true_lead is not None, true_lead, energy)
        )
    return out
