"""The closed loop: a drive's load through the plant (a TECM), a chiller, and a controller.

Each 1 s tick k -> k+1: the controller sees the vehicle at sample k (`Observation`: what
the CAN bus carries then, and the heat the coolant took out over the last tick) and asks
for a cooling power; the chiller holds that command over the tick (`Chiller.step`); the
plant steps to the drive's current at k+1 with the coolant's mean heat removal and its
passive hA towards ambient (`Tecm.step_pack`). The temperature sensor reads the new
temperature as the estimator's sensor model describes it (first-order lag, noise,
quantisation: `models.estimation.sensor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import Tecm, TecmState
from packtherm.models.estimation.replay import SensorSpec
from packtherm.models.estimation.sensor import lag_step, quantise
from packtherm.models.units import KELVIN

from .chiller import Chiller, ChillerSpec


@dataclass(frozen=True)
class DriveLoad:
    """A drive's inputs at 1 Hz (pack current, discharge +) and its starting SOC (0-1)."""

    time_s: NDArray[np.float64]
    current_a: NDArray[np.float64]
    speed_kmh: NDArray[np.float64]
    pedal_pct: NDArray[np.float64]
    soc0: float
    bms_soc_pct: NDArray[np.float64] | None = None  # the BMS's SOC; None: the plant's own

    def __post_init__(self) -> None:
        n = len(self.time_s)
        if n < 2 or any(len(a) != n for a in (self.current_a, self.speed_kmh, self.pedal_pct)):
            raise ValueError("a drive needs >= 2 samples and equally long columns")
        if not np.all(np.diff(self.time_s) > 0):
            raise ValueError("time_s must be strictly increasing")


@dataclass(frozen=True)
class CoolingCase:
    """The thermal situation: ambient, the pack's start temperature, the limit (degC)."""

    ambient_c: float = 35.0
    start_c: float = 30.0
    limit_c: float = 35.0


# the CAN temperature as a vehicle reads it: 1 degC steps, the service config's noise
VEHICLE_SENSOR = SensorSpec(step_k=1.0, noise_k=0.02)


@dataclass(frozen=True)
class Observation:
    """What a controller sees at sample k (pack level, CAN units)."""

    k: int
    time_s: float
    current_a: float
    current_rms_a: float  # over the tick that ended at k
    voltage_v: float
    soc_pct: float  # the BMS's
    temp_reading_c: float  # the sensor's quantised reading
    ambient_c: float
    speed_kmh: float
    pedal_pct: float
    delivered_w: float  # heat the coolant took out of the pack over the tick to k


class Controller(Protocol):
    """Asks the chiller for a cooling power (W, 0 = off) each tick."""

    def command_w(self, obs: Observation) -> float: ...


@dataclass
class Trace:
    """One closed-loop run, per sample (index 0 the start; per-tick values at the tick's end)."""

    time_s: NDArray[np.float64]
    temp_c: NDArray[np.float64]  # the plant's true temperature
    reading_c: NDArray[np.float64]
    command_w: NDArray[np.float64]  # asked over the tick ending here
    output_w: NDArray[np.float64]  # the compressor's cooling output over that tick
    electric_w: NDArray[np.float64]
    delivered_w: NDArray[np.float64]  # mean heat out through the coolant over that tick
    heat_w: NDArray[np.float64]  # the pack's own heat over that tick
    states: list[TecmState] = field(repr=False, default_factory=list)
    electric_j: float = 0.0
    switches: int = 0


def plant_soc(tecm: Tecm, load: DriveLoad) -> NDArray[np.float64]:
    """The plant's coulomb-counted SOC (0-1) along the drive (it does not depend on cooling)."""
    i = np.asarray(load.current_a, dtype=float) / tecm.pack.parallel
    dq = 0.5 * (i[1:] + i[:-1]) * np.diff(load.time_s)
    q_as = tecm.cell.capacity_ah * 3600.0
    return np.concatenate([[load.soc0], load.soc0 - np.cumsum(dq) / q_as])


def run_closed_loop(
    tecm: Tecm,
    chiller_spec: ChillerSpec,
    load: DriveLoad,
    case: CoolingCase,
    controller: Controller,
    sensor: SensorSpec = VEHICLE_SENSOR,
    seed: int = 0,
) -> Trace:
    """Run `controller` on the plant `tecm` (its hA the passive cooling) over the drive;
    `sensor` makes the CAN temperature (its noise drawn from `seed`)."""
    rng = np.random.default_rng(seed)
    chiller = Chiller(chiller_spec)
    t, cur = np.asarray(load.time_s, float), np.asarray(load.current_a, float)
    n = len(t)
    amb_k = case.ambient_c + KELVIN
    soc_truth = plant_soc(tecm, load)
    bms = soc_truth * 100.0 if load.bms_soc_pct is None else load.bms_soc_pct
    noise = rng.normal(0.0, sensor.noise_k, n) if sensor.noise_k > 0 else np.zeros(n)
    noise += sensor.offset_k
    for a, b in sensor.dropouts_s:  # no reading in a dropout
        noise[(t >= a) & (t <= b)] = np.nan
    arrays = {name: np.zeros(n) for name in ("command", "output", "electric", "delivered", "heat")}
    temp, reading = np.empty(n), np.empty(n)
    p = tecm.pack.parallel
    state = tecm.rest_state(load.soc0, case.start_c)._replace(current_a=cur[0] / p)
    sensed_k = state.temp_k
    temp[0] = case.start_c
    reading[0] = float(quantise(case.start_c + noise[0], sensor.step_k))
    states = [state]
    voltage, rms, delivered = tecm.pack.series * tecm.voltage(state), abs(cur[0]), 0.0
    for k in range(n - 1):
        obs = Observation(
            k, float(t[k]), float(cur[k]), rms, voltage, float(bms[k]), float(reading[k]),
            case.ambient_c, float(load.speed_kmh[k]), float(load.pedal_pct[k]), delivered,
        )  # fmt: skip
        command = float(controller.command_w(obs))
        dt = float(t[k + 1] - t[k])
        delivered = chiller.step(command, dt)
        i0, i1 = state.current_a, cur[k + 1] / p
        rms = p * math.sqrt((i0 * i0 + i0 * i1 + i1 * i1) / 3.0)
        res = tecm.step(state, i1, dt, amb_k, removal_w=delivered / tecm.pack.cells)
        sensed_k = lag_step(sensed_k, state.temp_k, res.temp_k, dt, sensor.lag_s)
        state = res.state
        states.append(state)
        voltage = tecm.pack.series * res.voltage_v
        temp[k + 1] = res.temp_k - KELVIN
        reading[k + 1] = float(quantise(sensed_k - KELVIN + noise[k + 1], sensor.step_k))
        for name, value in (
            ("command", command), ("output", chiller.output_w), ("electric", chiller.electric_w),
            ("delivered", delivered), ("heat", tecm.pack_heat_w(res)),
        ):  # fmt: skip
            arrays[name][k + 1] = value
    return Trace(
        t, temp, reading, arrays["command"], arrays["output"], arrays["electric"],
        arrays["delivered"], arrays["heat"], states, chiller.electric_j, chiller.switches,
    )  # fmt: skip
