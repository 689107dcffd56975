"""The inputs a vehicle sends: what the 1 Hz loop samples and the models read.

Named as the drive-log columns they are (units in the names). `accel_mps2` is not one: it
is worked out from the speed (`packtherm.models.units.accel_from_speed`), and `time_s`
comes from the frames' clock.

`cooling_w` is the one input a vehicle may leave out without losing anything the models
need: the heat its active cooler (the chiller's coolant) takes out of the pack, W for the
whole pack, >= 0. Mapped, the estimator's model removes it each tick (its temperature and
learned factors stay right while the chiller runs); unmapped, or stale, it is 0. Drive
logs (`DRIVE_COLUMNS`) do not carry it.
"""

from __future__ import annotations

VEHICLE_INPUTS = (
    "speed_kmh",
    "accel_pedal_pct",
    "current_a",
    "voltage_v",
    "soc_pct",
    "temp_c",
    "ambient_c",
    "cooling_w",
)
COOLING_INPUT = "cooling_w"
# inputs a vehicle may leave out (0 then, and not reported missing); no drive-log column
OPTIONAL_INPUTS = (COOLING_INPUT,)
