"""Validity flags carried by model results (a bit set, cheap to combine in the 1 Hz loop)."""

from __future__ import annotations

import enum


class Flag(enum.IntFlag):
    """What a model result wants its reader to know; 0 means nothing to report."""

    SOC_OUTSIDE_GRID = 1  # parameters clamped at the SOC edge of their grid
    TEMP_OUTSIDE_GRID = 2  # parameters clamped at the temperature edge
    CURRENT_OUTSIDE_GRID = 4  # table mode only: clamped at the current edge
    VOLTAGE_BELOW_CUTOFF = 8
    VOLTAGE_ABOVE_CUTOFF = 16
    SOC_OUT_OF_RANGE = 32  # SOC left [0, 1]: the coulomb count is reported, never clamped


# Plain ints for the hot path (IntFlag arithmetic is slow in CPython).
SOC_GRID = int(Flag.SOC_OUTSIDE_GRID)
TEMP_GRID = int(Flag.TEMP_OUTSIDE_GRID)
CURRENT_GRID = int(Flag.CURRENT_OUTSIDE_GRID)
V_LOW = int(Flag.VOLTAGE_BELOW_CUTOFF)
V_HIGH = int(Flag.VOLTAGE_ABOVE_CUTOFF)
SOC_RANGE = int(Flag.SOC_OUT_OF_RANGE)
