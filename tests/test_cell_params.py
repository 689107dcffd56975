"""Cell-parameter files: round trip, and one clear error naming the field for bad files."""

from __future__ import annotations

import copy
import subprocess
import sys

import numpy as np
import pytest
import yaml

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters, save_cell_parameters
from packtherm.models.cell.datasheet import TABLE1_CELL
from packtherm.models.cell.params import CellParameterError
from packtherm.service.cli import COMMANDS, build_parser

DEFAULT = bundled("cells/lfp-20ah.yaml")


@pytest.fixture(scope="module")
def default_dict():
    return yaml.safe_load(DEFAULT.read_text())


def write(tmp_path, d):
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize("name", ["lfp-20ah", "lfp-20ah-representative"])
def test_bundled_sets_load_and_cite_sources(name):
    d = yaml.safe_load(bundled(f"cells/{name}.yaml").read_text())
    cell = load_cell_parameters(bundled(f"cells/{name}.yaml"))
    assert cell.name == name
    assert (
        cell.capacity_ah == pytest.approx(TABLE1_CELL.capacity_ah, rel=1e-3)
        and cell.mass_kg == TABLE1_CELL.mass_kg
    )
    assert cell.current_dependence == "butler_volmer"
    assert d["sources"] and d["provenance"]["command"] and d["provenance"]["date"]


def test_save_load_round_trip(tmp_path):
    cell = load_cell_parameters(DEFAULT)
    out = tmp_path / "copy.yaml"
    save_cell_parameters(cell, out)
    again = load_cell_parameters(out)
    for k, v in cell.butler_volmer.items():
        assert np.array_equal(v, again.butler_volmer[k]), k
    assert np.array_equal(cell.ocv_v, again.ocv_v)
    assert again.metadata["sources"] == cell.metadata["sources"]


def _mutations():
    def drop_table(d):
        del d["tables"]["r1_ohm"]
        d["current_dependence"] = "table"

    def wrong_shape(d):
        d["butler_volmer"]["r0_ct_ohm"] = d["butler_volmer"]["r0_ct_ohm"][:-1]

    def non_monotonic(d):
        d["grid"]["temp_c"] = [15.0, 35.0, 25.0, 45.0]

    def negative_resistance(d):
        d["butler_volmer"]["r2_inf_ohm"][3][1] = -1e-3

    def missing_scalar(d):
        del d["mass_kg"]

    def nan_value(d):
        d["ocv"]["ocv_v"][0][0] = float("nan")

    def bad_mode(d):
        d["current_dependence"] = "tafel"

    return [
        (drop_table, "tables.r1_ohm"),
        (wrong_shape, "butler_volmer.r0_ct_ohm"),
        (non_monotonic, "grid.temp_c"),
        (negative_resistance, "butler_volmer.r2_inf_ohm"),
        (missing_scalar, "mass_kg"),
        (nan_value, "ocv.ocv_v"),
        (bad_mode, "current_dependence"),
    ]


@pytest.mark.parametrize(("mutate", "field"), _mutations(), ids=lambda x: getattr(x, "__name__", x))
def test_invalid_file_names_the_field(tmp_path, default_dict, mutate, field):
    d = copy.deepcopy(default_dict)
    mutate(d)
    path = write(tmp_path, d)
    with pytest.raises(CellParameterError) as exc:
        load_cell_parameters(path)
    msg = str(exc.value)
    assert field in msg and str(path) in msg and "\n" not in msg


def test_cli_reports_bad_file_in_one_line(tmp_path, default_dict):
    d = copy.deepcopy(default_dict)
    d["grid"]["soc"] = d["grid"]["soc"][::-1]
    path = write(tmp_path, d)
    proc = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "cell", str(path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "grid.soc" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_version_and_help(capsys):
    out = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.startswith("packtherm ")
    helptext = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "--help"], capture_output=True, text=True
    )
    assert helptext.returncode == 0
    listed = " ".join(helptext.stdout.split("COMMAND", 2)[2].split())
    helps = {a.dest: a.help for a in build_parser()._subparsers._group_actions[0]._choices_actions}
    for name in COMMANDS:  # every subcommand is listed with its own help
        assert name in listed and " ".join(helps[name].split())[:40] in listed, name
        with pytest.raises(SystemExit) as done:
            build_parser().parse_args([name, "--help"])
        out = capsys.readouterr().out
        assert done.value.code == 0 and out.startswith(f"usage: packtherm {name}"), name
