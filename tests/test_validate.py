"""`packtherm validate`: zero error on a TECM-made drive, a measurable one on a perturbed cell."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters, save_cell_parameters
from packtherm.drivers.csv_log import write_drive_log
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN
from packtherm.service.cli import main


def _drive(tmp_path, cell, pack: PackLayout, cooling: float):
    """A 20-minute drive: 1 Hz pack current with 4C bursts and regeneration."""
    rng = np.random.default_rng(3)
    t = np.arange(1200.0)
    cell_i = 20.0 * np.sin(t / 40.0) + 40.0 * (np.sin(t / 7.0) > 0.8) + rng.normal(0, 5, len(t))
    ambient = 25.0 + 2.0 * t / t[-1]
    tecm = Tecm(cell, pack, cooling)
    traj = tecm.simulate(t, cell_i, tecm.rest_state(0.8, 25.0), ambient + KELVIN)
    table = {
        "time_s": t, "speed_kmh": np.zeros_like(t), "accel_mps2": np.zeros_like(t),
        "accel_pedal_pct": np.zeros_like(t), "current_a": cell_i * pack.parallel,
        "voltage_v": traj.voltage_v * pack.series, "soc_pct": traj.soc * 100,
        "temp_c": traj.temp_k - KELVIN, "ambient_c": ambient,
    }  # fmt: skip
    path = tmp_path / "drive.csv"
    write_drive_log(path, table)
    return path


def test_validate_zero_on_own_model_and_error_on_perturbed(tmp_path, capsys):
    cell = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
    pack = PackLayout(160, 5)
    drive = _drive(tmp_path, cell, pack, cooling=1.5)
    args = ["validate", str(drive), "--pack", "160S5P", "--cooling", "1.5"]
    assert main([*args, "--out", str(tmp_path / "same")]) == 0
    rep = json.loads((tmp_path / "same" / "report.json").read_text())
    f = rep["files"][0]
    # only the CSV rounding remains (pack voltage 1 mV / 160 cells, temperature 1e-4 K)
    assert f["voltage_max_abs_v"] < 2e-5 and f["temp_max_abs_k"] < 2e-4
    assert f["temp_rise_k"] > 0.3
    assert (tmp_path / "same" / "drive.png").stat().st_size > 1000
    for key in ("voltage_mae_v", "voltage_rmse_v", "temp_mae_k", "temp_rmse_k"):
        assert key in rep["overall"]

    hot = {k: v * 1.2 if k.startswith("r") else v for k, v in cell.butler_volmer.items()}
    hot = {k: (hot[k] if not k.endswith("iref_a") else v) for k, v in cell.butler_volmer.items()}
    perturbed = tmp_path / "r_plus_20.yaml"
    save_cell_parameters(dataclasses.replace(cell, butler_volmer=hot), perturbed)
    assert main([*args, "--cell", str(perturbed), "--out", str(tmp_path / "pert")]) == 0
    g = json.loads((tmp_path / "pert" / "report.json").read_text())["files"][0]
    assert g["voltage_mae_v"] > 5e-3  # 20 % more resistance at ~1-4C: several mV
    assert g["temp_max_abs_k"] > 0.05  # and more heat
    capsys.readouterr()


def test_validate_bad_pack_is_one_line(tmp_path, capsys):
    drive = _drive(tmp_path, load_cell_parameters(bundled("cells/lfp-20ah.yaml")),
                   PackLayout(160, 20), 0.0)  # fmt: skip
    assert main(["validate", str(drive), "--pack", "160x20", "--out", str(tmp_path)]) == 2
    assert "160x20" in capsys.readouterr().err
