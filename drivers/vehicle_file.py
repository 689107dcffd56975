"""Vehicle files (YAML, `schema: packtherm.vehicle/1`): read and validate."""

from __future__ import annotations

from pathlib import Path

from packtherm.models.drive.vehicle import (
    VehicleParameterError,
    VehicleParameters,
    vehicle_from_dict,
)

from .yaml_file import read_yaml_mapping


def load_vehicle(path: str | Path) -> VehicleParameters:
    """Read and validate a vehicle YAML file."""
    return vehicle_from_dict(read_yaml_mapping(path, VehicleParameterError), origin=str(path))
