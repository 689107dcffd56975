"""Thermal equivalent circuit model (paper section 2, eq. 1-11), one cell standing for the pack.

Electrical: U = OCV(SOC, T) - I R0 - U1 - U2 with two RC branches (eq. 1-3), discharge
current positive. Each step is discretised exactly for a current that is linear over the
step (first-order hold; zero-order hold is the special case i0 = i1), so the result does
not depend on a small time step. SOC is coulomb-counted.

Heat (Bernardi): irreversible = R0 <I^2> + sum_k <U_k^2>/R_k, i.e. the ohmic drop with the
mean of I^2 over the step (not the square of the mean) plus what the RC branches' resistors
dissipate (their own current U_k/R_k, not the terminal current); reversible = -I T dOCV/dT
(with discharge positive; the paper's eq. 7-8 '+' would need charge-positive current).

Thermal: lumped mass m c with convective cooling hA towards an ambient/coolant temperature
(eq. 10-11), integrated exactly for the step's constant mean heat rate. Pack scaling follows
docs/architecture.md: cell current = pack current / parallel and the pack's thermal mass is the sum of
its cells', so one cell and the pack share one temperature (not the paper's eq. 9).

Parameters are evaluated once per step at the start state (SOC, T) and the step's RMS
current; the ohmic drop of the end-of-step voltage uses R0 at the end current itself (a
current that reverses within a step has a small RMS, and R0 falls with current). `Tecm.step` is the scalar path for the 1 Hz loop; `Tecm.simulate` is the
vectorised path for whole profiles, solving the same discrete equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..units import KELVIN
from . import flags as fl
from .exact_steps import (
    affine_scan,
    rc_heat_many,
    rc_scan,
    rc_step,
    rc_step_scaled,
    thermal_step_factors,
    thermal_step_factors_many,
)
from .params import CellParameters

Hold = Literal["linear", "zoh"]
HOLDS: tuple[Hold, ...] = ("linear", "zoh")


def _check_hold(hold: str) -> None:
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {', '.join(HOLDS)}, got {hold!r}")


@dataclass(frozen=True)
class PackLayout:
    """`series` x `parallel` identical cells (paper: 160S20P)."""

    series: int = 160
    parallel: int = 20

    def __post_init__(self) -> None:
        if self.series < 1 or self.parallel < 1:
            raise ValueError(
                f"pack layout must be at least 1S1P, got {self.series}S{self.parallel}P"
            )

    @classmethod
    def parse(cls, text: str) -> PackLayout:
        """'160S20P' (case-insensitive) -> PackLayout(160, 20)."""
        t = text.strip().upper()
        try:
            s, rest = t.split("S", 1)
            if not rest.endswith("P"):
                raise ValueError
            return cls(int(s), int(rest[:-1]))
        except ValueError:
            raise ValueError(f"pack layout must look like '160S20P', got {text!r}") from None

    @property
    def cells(self) -> int:
        return self.series * self.parallel

    def __str__(self) -> str:
        return f"{self.series}S{self.parallel}P"


class TecmState(NamedTuple):
    """Cell state between steps. `current_a` is the current at the state's instant."""

    soc: float
    u_rc1_v: float
    u_rc2_v: float
    temp_k: float
    current_a: float = 0.0


class TecmStep(NamedTuple):
    """Result of one step: the new state (first five fields) and what happened over the step."""

    soc: float
    u_rc1_v: float
    u_rc2_v: float
    temp_k: float
    current_a: float
    voltage_v: float  # cell terminal voltage at the end of the step
    heat_w: float  # mean cell heat rate over the step (irreversible + reversible)
    heat_irrev_w: float
    heat_rev_w: float
    flags: int  # packtherm.models.cell.flags bit set

    @property
    def state(self) -> TecmState:
        return TecmState(self.soc, self.u_rc1_v, self.u_rc2_v, self.temp_k, self.current_a)


class TecmArrays(NamedTuple):
    """TECM states as arrays: N states advanced over one step (`Tecm.step_many`), or a whole
    profile (`Tecm.simulate`, with the profile's `time_s` and `current_a`: index 0 is the
    initial state, and heat arrays hold the mean over the step ending at that sample, 0 at
    index 0)."""

    soc: NDArray[np.float64]
    u_rc1_v: NDArray[np.float64]
    u_rc2_v: NDArray[np.float64]
    temp_k: NDArray[np.float64]
    voltage_v: NDArray[np.float64]
    heat_w: NDArray[np.float64]
    heat_irrev_w: NDArray[np.float64]
    heat_rev_w: NDArray[np.float64]
    flags: NDArray[np.int64] | None  # None when `step_many` was asked for none
    time_s: NDArray[np.float64] | None = None  # simulate only
    current_a: NDArray[np.float64] | None = None  # simulate only


class Tecm:
    """The TECM for one cell type in a pack layout, with optional convective cooling.

    `cooling_w_per_k` is hA per cell (W/K) towards the ambient/coolant temperature given to
    each step; 0 is insulated, as in the paper's chamber tests.
    """

    def __init__(
        self,
        cell: CellParameters,
        pack: PackLayout | None = None,
        cooling_w_per_k: float = 0.0,
    ):
        if cooling_w_per_k < 0:
            raise ValueError(f"cooling_w_per_k must be >= 0, got {cooling_w_per_k}")
        self.cell = cell
        self.pack = pack or PackLayout()
        self.cooling_w_per_k = float(cooling_w_per_k)
        self._q_as = cell.capacity_ah * 3600.0
        self._mc = cell.thermal_mass_j_per_k

    # ------------------------------------------------------------------ state helpers

    def rest_state(self, soc: float, temp_c: float) -> TecmState:
        """A rested cell: no polarisation, no current."""
        return TecmState(soc, 0.0, 0.0, temp_c + KELVIN, 0.0)

    def voltage(self, state: TecmState, r0_ohm: float | None = None) -> float:
        """Cell terminal voltage of a state (eq. 1), R0 looked up at the state if not given."""
        if r0_ohm is None:
            r0_ohm = self.cell.rc_at(state.soc, state.temp_k - KELVIN, abs(state.current_a))[0][0]
        ocv = self.cell.ocv_at(state.soc, state.temp_k - KELVIN)
        return ocv - state.current_a * r0_ohm - state.u_rc1_v - state.u_rc2_v

    # ------------------------------------------------------------------ scalar path

    def step(
        self,
        state: TecmState,
        current_a: float,
        dt_s: float,
        ambient_k: float,
        current_rms_a: float | None = None,
        hold: Hold = "linear",
        removal_w: float = 0.0,
    ) -> TecmStep:
        """Advance one cell by dt_s to the sample `current_a` (cell current, discharge +).

        `hold="linear"` reads the current as linear from `state.current_a` to `current_a`
        (a sampled log); `"zoh"` as constant `current_a` over the step. `current_rms_a`, if
        the caller measured it, replaces the hold's mean of I^2 in the heat. `removal_w` is
        heat taken out of the cell by an active cooler (W per cell, constant over the step,
        > 0 cools) on top of hA towards ambient: m c dT/dt = Q - hA (T - T_amb) - removal.
        """
        # float(): numpy scalars would make every later operation ~3x slower
        i1 = float(current_a)
        if hold == "linear":
            i0 = float(state.current_a)
        elif hold == "zoh":
            i0 = i1
        else:
            _check_hold(hold)
        if current_rms_a is None:
            ms = (i0 * i0 + i0 * i1 + i1 * i1) / 3.0
        else:
            ms = current_rms_a * current_rms_a
        i_mean = 0.5 * (i0 + i1)
        cell = self.cell
        t0 = state.temp_k
        (r0, r1, r2, c1, c2), r0_end, flags = cell.rc_step_at(
            state.soc, t0 - KELVIN, math.sqrt(ms), abs(i1)
        )
        u1, sq1 = rc_step(state.u_rc1_v, i0, i1, r1, c1, dt_s)
        u2, sq2 = rc_step(state.u_rc2_v, i0, i1, r2, c2, dt_s)
        q_irr = r0 * ms + (sq1 / r1 + sq2 / r2) / dt_s
        q_rev = -i_mean * t0 * cell.docv_dt_at(state.soc)
        q = q_irr + q_rev
        soc = state.soc - i_mean * dt_s / self._q_as
        decay, gain = thermal_step_factors(self.cooling_w_per_k * dt_s / self._mc)
        temp = ambient_k + (t0 - ambient_k) * decay + (q - removal_w) * dt_s / self._mc * gain
        v = cell.ocv_at(soc, temp - KELVIN) - i1 * r0_end - u1 - u2
        if v < cell.voltage_min_v:
            flags |= fl.V_LOW
        elif v > cell.voltage_max_v:
            flags |= fl.V_HIGH
        if soc < 0.0 or soc > 1.0:
            flags |= fl.SOC_RANGE
        return TecmStep(soc, u1, u2, temp, i1, v, q, q_irr, q_rev, flags)

    def step_many(
        self,
        soc: NDArray[np.float64],
        u_rc1_v: NDArray[np.float64],
        u_rc2_v: NDArray[np.float64],
        temp_k: NDArray[np.float64],
        current0_a: float,
        current_a: float,
        dt_s: float,
        ambient_k: float,
        current_rms_a: float | None = None,
        r_scale: float | NDArray[np.float64] = 1.0,
        cooling_scale: float | NDArray[np.float64] = 1.0,
        params_at: tuple[float, float] | None = None,
        ocv_temp_k: float | None = None,
        capacity_scale: float | NDArray[np.float64] = 1.0,
        heat_scale: float | NDArray[np.float64] = 1.0,
        with_flags: bool = True,
        removal_w: float = 0.0,
    ) -> TecmArrays:
        """`step` for N cell states at once under the same current (e.g. a filter's sigma points).

        Each state starts at (soc, u_rc1_v, u_rc2_v, temp_k), arrays of N, with cell current `current0_a`
        and goes linearly to `current_a` over `dt_s` (zero-order hold: pass the same value
        twice). The formulas are `step`'s own (`rc_step`), so with the defaults each
        element equals `step` from that state to rounding (tested). What an estimator adds,
        per state or shared:

        - `r_scale` multiplies R0, R1 and R2 and divides C1 and C2 after the lookup: an aged
          or mis-identified cell's resistance, with its time constants kept; the heat
          follows;
        - `cooling_scale` multiplies hA, `capacity_scale` the capacity (a faded cell);
        - `heat_scale` multiplies the heat that warms the cell (the returned heat is the
          model's own): a heat model's error, whether in the heat made or the heat capacity;
        - `params_at=(soc, temp_k)` looks R, C, R0 at the end current and dOCV/dT up once
          at that point for all states instead of at each state's own: one lookup, and a
          state's temperature cannot change its resistance. With one time constant per
          branch, each branch's voltage and dissipation are linear and quadratic in (U0,
          r_scale), so three scalar `rc_step`s serve all N states (`rc_step_scaled`);
        - `ocv_temp_k` reads the terminal voltage's OCV at that temperature (at each
          state's own end SOC) instead of at each state's end temperature, so a voltage
          error is not read as a temperature error;
        - `with_flags=False` skips the range flags (an estimator's sigma points need none;
          they cost a tenth of the step);
        - `removal_w`: heat an active cooler takes out (W per cell, as in `step`).
        """
        soc = np.asarray(soc, dtype=float)
        n = soc.shape[0]
        temp0 = np.asarray(temp_k, dtype=float)
        i0, i1 = float(current0_a), float(current_a)
        ms = (i0 * i0 + i0 * i1 + i1 * i1) / 3.0 if current_rms_a is None else current_rms_a**2
        i_mean = 0.5 * (i0 + i1)
        cell = self.cell
        scale = np.asarray(r_scale, dtype=float)
        ua, ub = np.asarray(u_rc1_v, dtype=float), np.asarray(u_rc2_v, dtype=float)
        docv: NDArray[np.float64] | float
        if params_at is None:
            params, r0_end, flags = cell.rc_step_at_many(
                soc, temp0 - KELVIN, np.full(n, math.sqrt(ms)), np.full(n, abs(i1))
            )
            r0, r1, r2, c1, c2 = params.T
            docv = cell.docv_dt_at_many(soc)
            ex, em = np.exp, np.expm1
            u1, sq1 = rc_step(ua, i0, i1, r1 * scale, c1 / scale, dt_s, ex, em)
            u2, sq2 = rc_step(ub, i0, i1, r2 * scale, c2 / scale, dt_s, ex, em)
        else:
            (r0, r1, r2, c1, c2), r0_end, flag = cell.rc_step_at(
                params_at[0], params_at[1] - KELVIN, math.sqrt(ms), abs(i1)
            )
            docv = cell.docv_dt_at(params_at[0])  # one value for all N states
            flags = np.full(n, flag, dtype=np.int64) if with_flags else None
            u1, sq1 = rc_step_scaled(ua, i0, i1, r1, c1, dt_s, scale)
            u2, sq2 = rc_step_scaled(ub, i0, i1, r2, c2, dt_s, scale)
        q_irr = scale * r0 * ms + (sq1 / r1 + sq2 / r2) / (scale * dt_s)
        q_rev = -i_mean * temp0 * docv
        q = q_irr + q_rev
        warming = q * np.asarray(heat_scale, dtype=float) - removal_w
        soc1 = soc - i_mean * dt_s / (self._q_as * np.asarray(capacity_scale, dtype=float))
        if self.cooling_w_per_k > 0.0:
            x = self.cooling_w_per_k * np.asarray(cooling_scale, dtype=float) * dt_s / self._mc
            decay, gain = thermal_step_factors_many(x)
            temp1 = ambient_k + (temp0 - ambient_k) * decay + warming * dt_s / self._mc * gain
        else:  # insulated: thermal_step_factors(0) = (1, 1)
            temp1 = temp0 + warming * dt_s / self._mc
        if ocv_temp_k is None:
            ocv = cell.ocv_at_many(soc1, temp1 - KELVIN)
        else:
            ocv = cell.ocv_at_one_temp(soc1, ocv_temp_k - KELVIN)
        v = ocv - i1 * (r0_end * scale) - u1 - u2
        if not with_flags:
            return TecmArrays(soc1, u1, u2, temp1, v, q, q_irr, q_rev, None)
        flags = flags | (v < cell.voltage_min_v) * fl.V_LOW | (v > cell.voltage_max_v) * fl.V_HIGH
        flags |= ((soc1 < 0.0) | (soc1 > 1.0)) * fl.SOC_RANGE
        return TecmArrays(soc1, u1, u2, temp1, v, q, q_irr, q_rev, flags)

    def step_pack(
        self,
        state: TecmState,
        pack_current_a: float,
        dt_s: float,
        ambient_k: float,
        pack_current_rms_a: float | None = None,
        hold: Hold = "linear",
        pack_removal_w: float = 0.0,
    ) -> TecmStep:
        """`step` driven by the pack current (and a cooler's pack heat removal, W); the
        result is per cell (see `pack_*`)."""
        p = self.pack.parallel
        rms = None if pack_current_rms_a is None else pack_current_rms_a / p
        removal = pack_removal_w / self.pack.cells
        return self.step(state, pack_current_a / p, dt_s, ambient_k, rms, hold, removal)

    def pack_voltage_v(self, result: TecmStep | TecmState) -> float:
        return self.pack.series * result.voltage_v  # type: ignore[union-attr]

    def pack_heat_w(self, result: TecmStep) -> float:
        return self.pack.cells * result.heat_w

    # ------------------------------------------------------------------ vectorised path

    def simulate(
        self,
        time_s: NDArray[np.float64],
        current_a: NDArray[np.float64],
        initial: TecmState,
        ambient_k: float | NDArray[np.float64],
        current_rms_a: NDArray[np.float64] | None = None,
        hold: Hold = "linear",
        tol_k: float = 1e-11,
        max_iter: int = 60,
    ) -> TecmArrays:
        """Whole-profile run on sampled cell current (index 0 is the initial instant).

        The same discrete equations as `step`, solved vectorised: SOC by cumulative sum, the
        RC branches and the temperature by `affine_scan`, and the weak dependence of the
        parameters on temperature by fixed-point iteration on the temperature trajectory
        until it changes by less than `tol_k`. `initial.current_a` is ignored: the
        profile's first sample is the current at the initial instant.
        `current_rms_a[n]` (n >= 1), if given, is the RMS over the step ending at n.
        """
        _check_hold(hold)
        t = np.asarray(time_s, dtype=float)
        i = np.asarray(current_a, dtype=float)
        n = len(t)
        if n < 2 or len(i) != n:
            raise ValueError("time_s and current_a must have the same length >= 2")
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise ValueError("time_s must be strictly increasing")
        i1 = i[1:]
        i0 = i[:-1] if hold == "linear" else i1
        if current_rms_a is None:
            ms = (i0 * i0 + i0 * i1 + i1 * i1) / 3.0
        else:
            ms = np.asarray(current_rms_a, dtype=float)[1:] ** 2
        i_mean = 0.5 * (i0 + i1)
        amb = np.broadcast_to(np.asarray(ambient_k, dtype=float), (n,))[1:]
        soc = np.empty(n)
        soc[0] = initial.soc
        soc[1:] = initial.soc - np.cumsum(i_mean * dt) / self._q_as
        docv = self.cell.docv_dt_at_many(soc[:-1])
        irms = np.sqrt(ms)
        decay, gain = thermal_step_factors_many(self.cooling_w_per_k * dt / self._mc)

        temp = np.full(n, initial.temp_k)
        for _ in range(max_iter):
            params, r0_end, flags = self.cell.rc_step_at_many(
                soc[:-1], temp[:-1] - KELVIN, irms, np.abs(i1)
            )
            r0, r1, r2, c1, c2 = params.T
            u1 = rc_scan(initial.u_rc1_v, i0, i1, r1, r1 * c1, dt)
            u2 = rc_scan(initial.u_rc2_v, i0, i1, r2, r2 * c2, dt)
            sq1 = rc_heat_many(u1[:-1], i0, i1, r1, c1, dt)
            sq2 = rc_heat_many(u2[:-1], i0, i1, r2, c2, dt)
            q_irr = r0 * ms + (sq1 / r1 + sq2 / r2) / dt
            q_rev = -i_mean * temp[:-1] * docv
            q = q_irr + q_rev
            new_temp = affine_scan(
                decay, amb * (1.0 - decay) + q * dt / self._mc * gain, initial.temp_k
            )
            change = float(np.max(np.abs(new_temp - temp)))
            temp = new_temp
            if change < tol_k:
                break

        volt = np.empty(n)
        volt[1:] = self.cell.ocv_at_many(soc[1:], temp[1:] - KELVIN) - i1 * r0_end - u1[1:] - u2[1:]
        volt[0] = self.voltage(
            TecmState(initial.soc, initial.u_rc1_v, initial.u_rc2_v, initial.temp_k, i[0])
        )
        all_flags = np.zeros(n, dtype=np.int64)
        all_flags[1:] = flags
        all_flags[1:] |= np.where(volt[1:] < self.cell.voltage_min_v, fl.V_LOW, 0)
        all_flags[1:] |= np.where(volt[1:] > self.cell.voltage_max_v, fl.V_HIGH, 0)
        all_flags[1:] |= np.where((soc[1:] < 0) | (soc[1:] > 1), fl.SOC_RANGE, 0)
        pad = lambda x: np.concatenate([[0.0], x])  # noqa: E731
        heat = pad(q), pad(q_irr), pad(q_rev)
        return TecmArrays(soc, u1, u2, temp, volt, *heat, all_flags, time_s=t, current_a=i)
