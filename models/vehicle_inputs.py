"""The inputs a vehicle sends: what the 1 Hz loop samples and the models read.

Named as the drive-log columns they are (units in the names). `accel_mps2` is not one: it
is worked out from the speed (`packtherm.models.units.accel_from_speed`), and `time_s`
comes from the frames' clock.

`cooling_w` is the one input a vehicle may leave out without losing anything the models
need: the heat its active cooler (the chiller's coolant) takes out of the pack, W for the
whole pack, >= 0. Mapped, the estimator's model removes it each tick (its temperature and
learned factors stay right while the chiller runs); unmapped, or stale, it is 0.

`PLAN_INPUTS` announce a charge the vehicle's timetable knows is coming (its route
computer or the depot, sent at 1 Hz while a charge is announced): in how many seconds it
starts (negative once it has), how long it lasts, and its pack current (negative). The
heat-average forecast heats at its rate over the seconds of it it covers (`ChargePlan`).
Not sending them means no charge is announced: they are never stale.

Drive logs (`DRIVE_COLUMNS`) carry none of the optional inputs.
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
    "charge_in_s",
    "charge_duration_s",
    "charge_current_a",
)
COOLING_INPUT = "cooling_w"
PLAN_INPUTS = ("charge_in_s", "charge_duration_s", "charge_current_a")
# inputs a vehicle may leave out (not reported missing); no drive-log column
OPTIONAL_INPUTS = (COOLING_INPUT, *PLAN_INPUTS)
