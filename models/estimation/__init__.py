"""Kalman-corrected TECM: the temperature and SOC estimate of the 1 Hz loop.

`Estimator(tecm, EstimatorConfig(...)).step(dt_s, current_a, current_rms_a, voltage_v,
temp_sensor_c, soc_bms_pct, ambient_c) -> Estimate`, pack-level inputs, NaN for a stale
one. Modules, one job each: `config` (settings and their validation), `layout` (what the
state holds, and where), `inputs` (which of a tick's values are measurements), `process`
(the sigma points through the TECM, process noise), `updates` (voltage and BMS SOC),
`temperature_update` (the quantised sensor's update), `sensor` (what a lagged, quantised
reading says), `unscented` (sigma points and updates around filterpy), `guard`
(chi-square divergence test), `initial` (where the filter starts), `estimate` (what a
tick gives), `persistence` (the state as JSON), `estimator` (the filter, gluing them),
`consistency` (what a quantised sensor can tell about hA at all), `replay` (a drive log
against truth), `signals` (sensor and BMS signals made from truth, for benches),
`perturb` (a mis-set cell). Numerics only: no I/O.
"""

from .config import EstimatorConfig, EstimatorConfigError
from .estimator import Estimate, Estimator
from .perturb import perturb_cell
from .signals import simulate_bms_soc, simulate_temp_sensor

__all__ = [
    "Estimate",
    "Estimator",
    "EstimatorConfig",
    "EstimatorConfigError",
    "perturb_cell",
    "simulate_bms_soc",
    "simulate_temp_sensor",
]
