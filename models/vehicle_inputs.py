"""The inputs a vehicle sends: what the 1 Hz loop samples and the models read.

Named as the drive-log columns they are (units in the names). `accel_mps2` is not one: it
is worked out from the speed (`packtherm.models.units.accel_from_speed`), and `time_s`
comes from the frames' clock.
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
)
