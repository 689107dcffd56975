"""Which quantities the filter's state holds, in which order.

Always the cell's [soc, u_rc1_v, u_rc2_v, temp_k]; then, as the configuration and the
TECM ask, ln of the resistance factor, ln of the cooling factor (only where there is
cooling to scale), ln of the capacity factor (a faded cell), ln of a factor on the heat
that warms the cell (the heat model's own error: heat made, heat capacity), the sensor's
own temperature (a lagged sensor) and the sensor's offset (an unknown offset to learn), a
slow bias of the model's voltage (OCV error; only beside a BMS SOC) and the BMS SOC's own
slowly wandering error. The factors are held as logarithms so that a sigma point can
never make a resistance or an hA negative, and a random walk in ln is a relative one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from .config import EstimatorConfig

CELL_STATES = ("soc", "u_rc1_v", "u_rc2_v", "temp_k")


@dataclass(frozen=True, slots=True)
class StatePositions:
    """Where each state sits in the state vector x; None where the layout does not hold it.
    The cell's four states are always first."""

    soc: int
    u_rc1_v: int
    u_rc2_v: int
    temp_k: int
    ln_r_scale: int | None
    ln_cooling_scale: int | None
    ln_capacity_scale: int | None
    ln_heat_scale: int | None
    sensor_temp_k: int | None
    sensor_offset_k: int | None
    voltage_bias_v: int | None
    soc_bms_bias: int | None

    @property
    def sensed_temp_k(self) -> int:
        """The temperature the sensor reads: its own (lagged) one, else the cell's."""
        return self.temp_k if self.sensor_temp_k is None else self.sensor_temp_k


@dataclass(frozen=True)
class StateLayout:
    names: tuple[str, ...]

    @classmethod
    def build(cls, config: EstimatorConfig, has_cooling: bool) -> StateLayout:
        names = list(CELL_STATES)
        if config.learn_r_scale:
            names.append("ln_r_scale")
        if config.learn_cooling and has_cooling:
            names.append("ln_cooling_scale")
        if config.learn_capacity:
            names.append("ln_capacity_scale")
        if config.learn_heat_scale:
            names.append("ln_heat_scale")
        if config.sensor_lag_s > 0:
            names.append("sensor_temp_k")
        if config.sensor_offset_sigma_k > 0:
            names.append("sensor_offset_k")
        if config.voltage_bias_sigma_v > 0 and config.use_soc_bms:
            # beside a BMS SOC the bias takes the OCV's model error off the voltage; without
            # one, on LFP's plateau (0.5 mV per % SOC at 44-64 %) a bias and an SOC error
            # look alike and the bias kept voltage-only SOC 3-4 % off (measured: end error
            # median 1.12 % -> 0.67 %, worst 15.8 % -> 2.7 % on the train and val drives)
            names.append("voltage_bias_v")
        if config.use_soc_bms and config.soc_bms_bias_sigma > 0:
            names.append("soc_bms_bias")
        return cls(tuple(names))

    @property
    def n(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int | None:
        """Position of a state, or None when this layout does not hold it."""
        return self.names.index(name) if name in self.names else None

    @property
    def positions(self) -> StatePositions:
        """Every state's position by name."""
        found = {f.name: self.index(f.name) for f in fields(StatePositions)}
        return StatePositions(**found)  # type: ignore[arg-type]  # the cell's four: always held
