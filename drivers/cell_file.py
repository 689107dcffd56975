"""Cell-parameter files (YAML, `schema: packtherm.cell/1`): read, validate, write.

The file is read here; its content is validated by `CellParameters.from_dict`, which
names the file and the field of any problem.
"""

from __future__ import annotations

from pathlib import Path

from packtherm.models.cell.params import CellParameterError, CellParameters

from .yaml_file import read_yaml_mapping, write_yaml


def load_cell_parameters(path: str | Path) -> CellParameters:
    """Read and validate a cell-parameter YAML file."""
    return CellParameters.from_dict(read_yaml_mapping(path, CellParameterError), origin=str(path))


def save_cell_parameters(params: CellParameters, path: str | Path) -> None:
    """Write `params` as YAML (flow style for the numeric lists, so tables stay readable)."""
    write_yaml(params.to_dict(), path)
