"""Synthetic HPPC logs from packtherm's own TECM, for identification round trips.

The HPPC schedule (`HppcProtocol`) is sampled with sharp current steps and run through
`Tecm.simulate` (linear hold) from a rested cell at the first SOC level, so the log has
exactly the columns and conventions of a lab HPPC CSV (docs/architecture.md): cell current with
discharge positive, terminal voltage, cell temperature, ambient, SOC in percent.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..cell.params import CellParameters
from ..cell.tecm import PackLayout, Tecm
from ..units import KELVIN
from .hppc import HppcProtocol
from .hppc_log import HppcLog
from .schedule import Segment, sample_schedule


def synthesize_hppc(
    cell: CellParameters,
    ambient_c: float,
    protocol: HppcProtocol | None = None,
    cooling_w_per_k: float = 0.0,
    dt_s: float | None = None,
) -> dict[str, NDArray[np.float64]]:
    """HPPC log (columns of the HPPC CSV) of `cell` at `ambient_c` under `protocol`.

    `cooling_w_per_k` is the chamber's hA per cell; a large value holds the cell at the
    ambient temperature (an ideal thermostat), 0 is insulated. `dt_s` is the logging
    period (default the protocol's).
    """
    protocol = protocol or HppcProtocol()
    return synthesize_log(
        cell, protocol.segments(cell.capacity_ah), ambient_c, protocol.start_soc,
        cooling_w_per_k, protocol.sample_s if dt_s is None else dt_s,
    )  # fmt: skip


def synthesize_log(
    cell: CellParameters,
    segments: list[Segment],
    ambient_c: float,
    soc0: float,
    cooling_w_per_k: float = 0.0,
    dt_s: float = 1.0,
) -> dict[str, NDArray[np.float64]]:
    """Any current schedule (HPPC, OCV test, ...) run through the TECM from a rested cell at
    `soc0`, as a log with the columns of the HPPC CSV."""
    time_s, current_a, _ = sample_schedule(segments, dt_s)
    tecm = Tecm(cell, PackLayout(1, 1), cooling_w_per_k)
    start = tecm.rest_state(soc0, ambient_c)
    traj = tecm.simulate(time_s, current_a, start, ambient_c + KELVIN, hold="linear")
    log = HppcLog(
        name="tecm",
        time_s=time_s,
        current_a=current_a,
        voltage_v=traj.voltage_v,
        temp_c=traj.temp_k - KELVIN,
        ambient_c=np.full(len(time_s), float(ambient_c)),
        soc_pct=traj.soc * 100.0,
    )
    return log.to_table()
