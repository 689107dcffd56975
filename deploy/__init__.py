"""Bundled data: cell parameters, vehicles, DBC, service config, sample CAN logs, examples.

The defaults every command falls back to are named here, once (paths under `deploy/`).
"""

from importlib.resources import files
from pathlib import Path

DEFAULT_CELL = "cells/lfp-20ah.yaml"  # identified from the physics reference at 15-45 degC
PLANT_CELL = "cells/lfp-20ah-fast-kinetics.yaml"  # cooling-sim's plant: another physics
DEFAULT_MODEL = "models/narx-city-bus.npz"  # the shipped NARX forecaster
DEFAULT_CONFIG = "config/default.yaml"  # the service's example configuration
DEFAULT_DBC = "can/packtherm.dbc"  # the bundled bus's CAN database
DEFAULT_LOG = "logs/bus-route-aggressive-25c.log.gz"  # the demo's candump log


def bundled(relative: str) -> Path:
    """Path of a file shipped under `deploy/` (e.g. `bundled(DEFAULT_CELL)`)."""
    return Path(str(files(__name__).joinpath(relative)))
