"""Bundled data: cell parameters, vehicles, DBC, service config, sample CAN logs, examples."""

from importlib.resources import files
from pathlib import Path


def bundled(relative: str) -> Path:
    """Path of a file shipped under `deploy/` (e.g. ``"cells/lfp-20ah.yaml"``)."""
    return Path(str(files(__name__).joinpath(relative)))
