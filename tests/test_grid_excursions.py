"""Runs outside the cell's parameter grid are said once per run and counted."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cell_factory import constant_cell

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.excursions import GridExcursions
from packtherm.models.cell.tecm import Tecm
from packtherm.models.units import KELVIN
from packtherm.service.cli import main

BUNDLED = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))  # 15-45 degC, SOC 0.1-1


def test_counts_and_furthest_excursion_per_axis_and_side():
    cell = constant_cell()  # table mode: SOC 0-1, 0-60 degC, |I| 1-60 A
    g = GridExcursions(cell)
    soc = np.array([0.5, 0.5, 0.5, 0.5, 0.5])
    temp = np.array([25.0, -5.0, -12.5, 61.0, 25.0])
    current = np.array([0.0, 10.0, -75.0, 60.0, np.nan])  # sign does not matter; 0 A is rest
    assert g.add_many(soc, temp, current) == 3
    d = g.to_dict()
    assert d["samples"] == 5 and d["samples_outside"] == 3
    assert d["temp_c"]["grid"] == [0.0, 60.0]
    assert d["temp_c"]["below"] == {"samples": 2, "max": 12.5}
    assert d["temp_c"]["above"] == {"samples": 1, "max": pytest.approx(1.0)}
    assert d["current_a"]["above"] == {"samples": 1, "max": 15.0}
    assert d["current_a"]["below"]["samples"] == 0  # below the smallest tested |I|: not counted
    assert d["soc"]["below"]["samples"] == d["soc"]["above"]["samples"] == 0

    one = GridExcursions(cell)  # the 1 Hz path, one sample at a time, says the same
    flags = [one.add(s, t, abs(i)) for s, t, i in zip(soc, temp, current, strict=True)]
    assert flags == [False, True, True, True, False] and one.to_dict() == d
    again = GridExcursions.from_dict(json.loads(json.dumps(d)), cell)  # the service resumes
    assert again.to_dict() == d
    again.merge(one)
    assert again.samples == 10 and again.below["temp_c"].samples == 4
    assert again.below["temp_c"].max == 12.5


def test_the_summary_says_which_axis_was_left_and_by_how_much():
    g = GridExcursions(BUNDLED)
    assert g.summary() is None and "current_a" not in g.edges  # Butler-Volmer: no current edge
    g.add_many([0.9, 0.05], [-10.0, -9.9], [5.0, 500.0])
    text = g.summary()
    assert "\n" not in text
    assert "temperature up to 25 K below the grid's 15 °C (2 of 2 samples)" in text
    assert "SOC up to 0.05 below the grid's 0.1 (1 of 2 samples)" in text


def test_a_trajectory_is_fed_in_cell_units():
    tecm = Tecm(BUNDLED)
    t = np.arange(0.0, 600.0)
    traj = tecm.simulate(t, np.full(t.size, 20.0), tecm.rest_state(0.5, 50.0), 50.0 + KELVIN)
    g = GridExcursions(BUNDLED)
    assert g.add_trajectory(traj) == t.size
    assert g.above["temp_c"].max == pytest.approx(traj.temp_k.max() - KELVIN - 45.0)


def _warnings(err: str) -> list[str]:
    return [line for line in err.splitlines() if "warning:" in line]


@pytest.fixture(scope="module")
def cold_drive(tmp_path_factory):
    """simulate --ambient -10 with the bundled cell (identified at 15-45 degC)."""
    out = tmp_path_factory.mktemp("cold")
    assert main(["simulate", "--cycle", "nedc", "--ambient", "-10", "--out", str(out)]) == 0
    return out


def test_simulate_outside_the_grid_warns_once_and_reports_the_counts(tmp_path, capsys):
    assert main(["simulate", "--cycle", "nedc", "--ambient", "-10", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    warnings = _warnings(err)
    assert len(warnings) == 1, err
    assert warnings[0].startswith("packtherm simulate: warning: outside the cell's parameter grid")
    assert "temperature up to 25 K below the grid's 15 °C" in warnings[0]
    summary = json.loads((tmp_path / "summary.json").read_text())
    g = summary["grid_excursions"]
    assert g["samples"] == g["samples_outside"] == g["temp_c"]["below"]["samples"] == 1181
    assert g["temp_c"]["below"]["max"] == pytest.approx(25.0, abs=0.01)


def test_simulate_on_the_grid_says_nothing(tmp_path, capsys):
    assert main(["simulate", "--cycle", "nedc", "--ambient", "25", "--out", str(tmp_path)]) == 0
    assert _warnings(capsys.readouterr().err) == []
    g = json.loads((tmp_path / "summary.json").read_text())["grid_excursions"]
    assert g["samples"] == 1181 and g["samples_outside"] == 0


def test_validate_warns_once_per_run_and_reports_per_file(cold_drive, tmp_path, capsys):
    drive = cold_drive / "drive.csv"
    capsys.readouterr()
    rc = main(["validate", str(drive), str(drive), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 0 and len(_warnings(err)) == 1, err
    assert "packtherm validate: warning:" in err and "(2362 of 2362 samples)" in err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["files"][0]["grid_excursions"]["temp_c"]["below"]["samples"] == 1181
    assert report["overall"]["grid_excursions"]["samples_outside"] == 2362


def test_estimate_warns_once_and_reports(cold_drive, tmp_path, capsys):
    capsys.readouterr()
    rc = main(["estimate", str(cold_drive / "drive.csv"), "--no-plot", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 0 and len(_warnings(err)) == 1 and "packtherm estimate: warning:" in err, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["grid_excursions"]["temp_c"]["below"]["samples"] > 1000
    report = json.loads((tmp_path / "drive" / "report.json").read_text())
    assert report["grid_excursions"]["temp_c"]["below"]["max"] == pytest.approx(25.0, abs=0.5)
