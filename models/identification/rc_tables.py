"""The identified pulses as parameter tables: the grid's axes, RC tables over SOC x T x |I|,
and the Butler-Volmer current dependence per SOC x T; the two branches ordered fast, slow
at every node (`order_branches`).

Pulses are grouped by |current| into the current axis (within 5 %) and the levels' rested
SOC into the SOC axis (within 1 % SOC); each parameter is mapped onto the grid through the
TECM's own interpolation at each pulse's real SOC and temperature (`grid.fit_grid`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cell.params import RC_NAMES
from .grid import fit_butler_volmer, fit_grid
from .level_types import PulseFit
from .log_fit import LogFits
from .segments import IdentificationError

CURRENT_CLUSTER = 0.05  # pulse currents within 5 % form one current-axis value
SOC_CLUSTER = 0.01  # rested SOCs within 1 % SOC are one grid level


@dataclass(frozen=True)
class GridAxes:
    """The identified grid and every pulse with the log it came from."""

    soc: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    current_a: NDArray[np.float64]
    pulses: list[tuple[LogFits, PulseFit]]

    def current_class(self, p: PulseFit) -> int:
        """Index of the current-axis value a pulse belongs to."""
        return int(np.argmin(np.abs(self.current_a - abs(p.current_a))))


def grid_axes(per_log: Sequence[LogFits]) -> GridAxes:
    """Axes from the fitted logs: grid temperatures, clustered currents and SOC levels."""
    temps = np.array(sorted({pl.temp_c for pl in per_log}))
    pulses = [(pl, p) for pl in per_log for f in pl.fits for p in f.pulses]
    currents = _cluster([abs(p.current_a) for _, p in pulses], CURRENT_CLUSTER, True)
    soc_axis = np.round(
        _cluster([f.soc0 for pl in per_log for f in pl.fits], SOC_CLUSTER, False), 6
    )
    return GridAxes(soc_axis, temps, currents, pulses)


R0_EDGES = {"mean": "r0_ohm", "end": "r0_end_ohm"}  # which of a pulse's R0 values


def rc_tables(
    axes: GridAxes, r0_edge: str = "mean", keys: Sequence[str] = RC_NAMES
) -> tuple[dict[str, NDArray[np.float64]], list[dict[str, Any]]]:
    """The `keys` of R0, R1, R2, C1, C2 on (SOC, T, |I|) and the nodes filled by
    interpolation; R0 the mean of each pulse's two edges, or its end edge alone
    (`R0_EDGES`)."""
    r0_key = R0_EDGES[r0_edge]
    shape = (len(axes.soc), len(axes.temp_c), len(axes.current_a))
    tables = {k: np.empty(shape) for k in keys}
    filled_nodes: list[dict[str, Any]] = []
    for c in range(len(axes.current_a)):
        in_class = [p for _, p in axes.pulses if axes.current_class(p) == c]
        ok = [p for p in in_class if p.ok]
        if not ok:
            raise IdentificationError(f"no usable pulse at {axes.current_a[c]:.3g} A")
        for key in keys:
            if key == "r0_ohm":  # the voltage steps measure it, whatever the RC fit did
                use = [p for p in in_class if r0_measured(p)]
            else:
                # where a branch vanished (R ~ 0), its C (~ tau / bound) is meaningless:
                # that node's C comes from its neighbours, or R x C interpolated between it
                # and them would give a branch of hours; and one such C (1e8 F) in the
                # least squares drags every node of the table (C1 of 300 F, tau1 0.1 s)
                use = [p for p in ok if not _vanished(key, p)]
            s_obs = np.array([p.soc_r0 if key == "r0_ohm" else p.soc for p in use])
            t_obs = np.array([p.temp_r0_c if key == "r0_ohm" else p.temp_c for p in use])
            vals = np.array([getattr(p, r0_key if key == "r0_ohm" else key) for p in use])
            try:
                grid, filled = fit_grid(axes.soc, axes.temp_c, s_obs, t_obs, vals)
            except ValueError as exc:
                raise IdentificationError(f"{axes.current_a[c]:.3g} A, {key}: {exc}") from None
            tables[key][:, :, c] = grid
            for a, b in zip(*np.nonzero(filled), strict=True):
                filled_nodes.append(
                    {"parameter": key, "soc": float(axes.soc[a]), "temp_c": float(axes.temp_c[b]),
                     "current_a": float(axes.current_a[c])}
                )  # fmt: skip
    if any(np.any(v <= 0) for v in tables.values()):
        bad = next(k for k, v in tables.items() if np.any(v <= 0))
        raise IdentificationError(f"identified {bad} is not positive everywhere")
    return tables, filled_nodes


def order_branches(
    tables: dict[str, NDArray[np.float64]], axes: GridAxes
) -> list[dict[str, float]]:
    """Swap the two RC branches, in place, at every (SOC, T) node whose first branch is the
    slower one (mean tau over current), so branch 1 is the fast one everywhere; the nodes
    swapped. Each node alone is the same model either way, but the TECM interpolates each
    table between nodes: with the labels crossed between neighbours it blends one node's
    fast branch with the other's slow one (a vanished slow branch, whose C2 comes from
    its neighbours, can leave tau2 below tau1)."""
    tau1 = np.mean(tables["r1_ohm"] * tables["c1_f"], axis=2)
    tau2 = np.mean(tables["r2_ohm"] * tables["c2_f"], axis=2)
    swap = tau1 > tau2
    for a, b in (("r1_ohm", "r2_ohm"), ("c1_f", "c2_f")):
        first = tables[a][swap].copy()
        tables[a][swap] = tables[b][swap]
        tables[b][swap] = first
    return [
        {"soc": float(axes.soc[i]), "temp_c": float(axes.temp_c[j]), "tau1_s": float(tau1[i, j]),
         "tau2_s": float(tau2[i, j])}
        for i, j in zip(*np.nonzero(swap), strict=True)
    ]  # fmt: skip


def r0_measured(p: PulseFit) -> bool:
    """Whether the pulse's R0 holds: its voltage steps gave a positive, finite value. A
    pulse whose RC fit failed (a 4C pulse of 30 s that no 2-RC shape follows) still
    measured R0 at its edges, and filling that node from the lower currents'
    Butler-Volmer curve misses it (long-pulses, 15 C, SOC 0.88, 80 A: 2.34 mOhm filled
    against 2.18 measured)."""
    return all(math.isfinite(r) and r > 0 for r in (p.r0_ohm, p.r0_end_ohm))


def _vanished(key: str, p: PulseFit) -> bool:
    """Whether the pulse's value of `key` is meaningless because its branch vanished."""
    return (key == "c1_f" and p.fast_branch_vanished) or (key == "c2_f" and p.slow_branch_vanished)


def butler_volmer_tables(
    axes: GridAxes,
    tables: dict[str, NDArray[np.float64]],
    resistances: tuple[str, ...] = ("r0", "r1", "r2"),
) -> tuple[dict[str, NDArray[np.float64]], dict[str, float]]:
    """Butler-Volmer (R_inf, R_ct, I_ref) per SOC x T for the `resistances` fitted to the
    tables' current dependence, C1 and C2 as the mean over current; and the worst
    relative residual of each resistance's fit."""
    bv: dict[str, NDArray[np.float64]] = {}
    residual: dict[str, float] = {}
    n_soc, n_temp = len(axes.soc), len(axes.temp_c)
    for r in resistances:
        inf_, ct, iref = (np.empty((n_soc, n_temp)) for _ in range(3))
        worst = 0.0
        for a in range(n_soc):
            for b in range(n_temp):
                (inf_[a, b], ct[a, b], iref[a, b]), res = fit_butler_volmer(
                    axes.current_a, tables[f"{r}_ohm"][a, b, :]
                )
                worst = max(worst, res)
        bv[f"{r}_inf_ohm"], bv[f"{r}_ct_ohm"], bv[f"{r}_iref_a"] = inf_, ct, iref
        residual[f"{r}_ohm"] = worst
    for cap in ("c1_f", "c2_f"):
        bv[cap] = tables[cap].mean(axis=2)
    return bv, residual


def _cluster(values: Sequence[float], tol: float, relative: bool) -> NDArray[np.float64]:
    """Sorted cluster centres of `values` (gaps larger than tol, or tol * value, split)."""
    xs = np.sort(np.asarray(values, dtype=float))
    groups = [[xs[0]]]
    for x in xs[1:]:
        ref = groups[-1][-1]
        if x - ref > (tol * abs(ref) if relative else tol):
            groups.append([x])
        else:
            groups[-1].append(x)
    return np.array([float(np.mean(g)) for g in groups])
