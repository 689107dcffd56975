"""The perfect-foresight oracle: the chiller schedule that knows the true future load.

The pack's heat depends on its temperature only weakly (the resistance's temperature
dependence), so over a drive the thermal model is, to a good approximation, linear in the
chiller's output: C dT/dt = Q(t) - hA (T - T_amb) - D(t), D the coolant's lag of the
compressor output u(t). With u constant over blocks of `block_s` (no shorter than the
chiller's minimum on/off times, so any block pattern is a schedule the chiller can run),
T(t) = T_free(t) - G(t) u, and minimising

    kelvin-minutes above the limit + `energy_weight` x electric kWh

over 0 <= u <= max is a linear programme (the excess (T - limit)+ by slack variables),
solved exactly by HiGHS (`scipy.optimize.linprog`). The chiller's least output makes the
real set non-convex: a block below half the least output is rounded to off, others up
to at least it. The pack's heat Q(t) is taken from the last closed-loop run with the
schedule, and the programme solved again (`iterations`), so the heat's temperature
dependence is followed; the whole is repeated for ceilings a little below the limit and
the best true run kept (`backoffs_k`). The default energy weight is a tie-break (0.05 K min per kWh):
the oracle first minimises the kelvin-minutes, then spends the least energy doing so.

How near optimal: `OracleResult.bound_kmin` is the programme's own optimum on the last
heat profile with finer blocks (`bound_block_s`) and no least output, a relaxation of
every schedule the chiller can run (on the linearised plant); the run's kelvin-minutes
are compared with it (docs/cooling.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from packtherm.models.cell.tecm import Tecm

from .chiller import ChillerSpec
from .loop import CoolingCase, DriveLoad, Observation, Trace, run_closed_loop
from .metrics import J_PER_KWH, score


class Schedule:
    """A controller that replays a fixed command per sample (W)."""

    name = "oracle"

    def __init__(self, command_w: NDArray[np.float64]) -> None:
        self.commands = np.asarray(command_w, dtype=float)

    def command_w(self, obs: Observation) -> float:
        return float(self.commands[obs.k])


@dataclass(frozen=True)
class OracleResult:
    schedule: Schedule
    trace: Trace
    lp_kmin: float  # the programme's optimum on the block grid (linearised plant)
    bound_kmin: float  # the finer relaxation's: no schedule does better (linearised)


def _responses(
    tecm: Tecm, chiller: ChillerSpec, time_s: NDArray[np.float64], block_s: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """G (N, B): the temperature drop at each sample per W of output in each block, and the
    block of each tick (tick k -> k+1 in block `blocks[k]`)."""
    t = np.asarray(time_s, float)
    n = len(t)
    dt = np.diff(t)
    blocks = ((t[:-1] - t[0]) // block_s).astype(np.int64)
    nb = int(blocks[-1]) + 1
    c_pack = tecm.pack.cells * tecm.cell.thermal_mass_j_per_k
    h_pack = tecm.pack.cells * tecm.cooling_w_per_k
    g = np.zeros((n, nb))
    drop = np.zeros(nb)  # temperature drop per W of each block's output
    coolant = np.zeros(nb)  # delivered W per W of each block's output
    tau = chiller.coolant_tau_s
    for k in range(n - 1):
        u = (np.arange(nb) == blocks[k]).astype(float)
        if tau > 0:
            e1 = -math.expm1(-dt[k] / tau)
            mean = u + (coolant - u) * tau / dt[k] * e1
            coolant = u + (coolant - u) * (1.0 - e1)
        else:
            mean = coolant = u
        x = h_pack * dt[k] / c_pack
        decay = math.exp(-x)
        gain = -math.expm1(-x) / x if x > 1e-12 else 1.0
        drop = drop * decay + mean * dt[k] / c_pack * gain
        g[k + 1] = drop
    return g, blocks


def _solve(
    free_c: NDArray[np.float64],
    g: NDArray[np.float64],
    dt: NDArray[np.float64],
    block_s: float,
    limit_c: float,
    chiller: ChillerSpec,
    energy_weight: float,
) -> tuple[NDArray[np.float64], float]:
    """The programme on (T_free, G): block outputs (W) and its kelvin-minutes."""
    n, nb = g.shape
    w = np.concatenate([[0.0], dt]) / 60.0  # K min per K of excess at each sample
    cost_u = energy_weight * block_s / chiller.cop / J_PER_KWH
    c = np.concatenate([np.full(nb, cost_u), w])
    # T_free - G u - limit <= s  <=>  -G u - s <= limit - T_free
    a_ub = np.hstack([-g, -np.eye(n)])
    b_ub = limit_c - free_c
    bounds = [(0.0, chiller.max_cooling_w)] * nb + [(0.0, None)] * n
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:
        raise ValueError(f"oracle programme not solved: {res.message}")
    u = res.x[:nb]
    return u, float(w @ res.x[nb:])


def oracle_schedule(
    tecm: Tecm,
    chiller: ChillerSpec,
    load: DriveLoad,
    case: CoolingCase,
    block_s: float = 60.0,
    bound_block_s: float = 20.0,
    energy_weight: float = 0.05,
    iterations: int = 2,
    stride: int = 5,
    backoffs_k: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2),
) -> OracleResult:
    """The oracle's schedule and run (module docstring). `stride` keeps every stride-th
    sample in the programme's excess (a coarser integral, a smaller programme). The
    programme is solved for the limit and for ceilings `backoffs_k` below it (the rounding
    and the linearisation can leave the true plant a little above a schedule that just
    holds the limit), and the schedule whose true run scores best is kept."""
    if block_s < max(chiller.min_on_s, chiller.min_off_s):
        raise ValueError("block_s must be at least the chiller's minimum on and off times")
    t = np.asarray(load.time_s, float)
    keep = np.arange(0, len(t), stride)
    dt_keep = np.diff(t[keep])
    g_full, blocks = _responses(tecm, chiller, t, block_s)
    best: tuple[float, Schedule, Trace, float, NDArray[np.float64]] | None = None
    for backoff_k in backoffs_k:
        schedule = Schedule(np.zeros(len(t)))
        trace = run_closed_loop(tecm, chiller, load, case, schedule)
        for _ in range(max(iterations, 1)):
            delivered_drop = g_full @ _block_outputs(trace, blocks, g_full.shape[1])
            free = trace.temp_c + delivered_drop  # the same heat without this run's cooling
            u, lp_kmin = _solve(
                free[keep], g_full[keep], dt_keep, block_s, case.limit_c - backoff_k, chiller,
                energy_weight,
            )  # fmt: skip
            u = np.where(u < 0.5 * chiller.min_cooling_w, 0.0, np.maximum(u, chiller.min_cooling_w))
            schedule = Schedule(np.concatenate([u[blocks], [0.0]]))  # [k]: held k -> k + 1
            trace = run_closed_loop(tecm, chiller, load, case, schedule)
        s = score(trace, case.limit_c)
        cost = s.kelvin_minutes_above_limit + energy_weight * s.chiller_energy_kwh
        if best is None or cost < best[0]:
            best = (cost, schedule, trace, lp_kmin, free)
    assert best is not None
    _, schedule, trace, lp_kmin, free = best
    g_fine, _ = _responses(tecm, chiller, t, bound_block_s)
    _, bound = _solve(
        free[keep], g_fine[keep], dt_keep, bound_block_s, case.limit_c, chiller, energy_weight
    )
    return OracleResult(schedule, trace, lp_kmin, bound)


def _block_outputs(trace: Trace, blocks: NDArray[np.int64], nb: int) -> NDArray[np.float64]:
    """The run's compressor output as block means (what `_responses`' G multiplies)."""
    out = np.zeros(nb)
    np.add.at(out, blocks, trace.output_w[1:])
    counts = np.bincount(blocks, minlength=nb)
    return out / np.maximum(counts, 1)
