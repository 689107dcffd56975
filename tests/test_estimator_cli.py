"""`packtherm estimate` on committed physics drives: outputs, accuracy, bad options."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from packtherm.service.cli import main

DATA = Path(__file__).resolve().parent / "data" / "reference"
BUS_15C = DATA / "accuracy" / "ref_bus-160s5p-15c-insulated.csv.gz"  # 20 min, cells up to 4.7C
COLUMNS = [
    "time_s",
    "temp_true_c",
    "temp_sensor_c",
    "temp_open_loop_c",
    "temp_est_c",
    "temp_est_sigma_k",
    "soc_true_pct",
    "soc_est_pct",
    "soc_est_sigma_pct",
    "r_scale_est",
]


def _run(tmp_path, name, *args, drive=BUS_15C, cooling="0"):
    out = tmp_path / name
    argv = ["estimate", str(drive), "--pack", "160S5P", "--cooling", cooling, "--out", str(out)]
    assert main([*argv, *map(str, args)]) == 0
    d = out / drive.name.removesuffix(".csv.gz")
    rows = list(csv.DictReader((d / "estimate.csv").open()))
    return json.loads((d / "report.json").read_text()), rows, d


def _col(rows, name):
    return np.array([float(r[name]) if r[name] else math.nan for r in rows])


def test_nominal_cell_beats_sensor_and_open_loop_on_physics_truth(tmp_path, capsys):
    rep, rows, d = _run(tmp_path, "nominal", "--sensor-step", "1.0")
    assert set(COLUMNS) <= set(rows[0])
    assert (d / "estimate.png").stat().st_size > 10_000
    t = rep["temperature_k"]
    assert t["estimate"]["rmse"] <= 0.05 and t["estimate"]["max"] <= 0.15
    assert t["estimate"]["rmse"] < t["sensor"]["rmse"]
    assert t["estimate"]["rmse"] <= t["open_loop"]["rmse"]
    assert rep["start_temp_error_k"] == pytest.approx(0.0, abs=1e-9)  # soaked at ambient
    assert rep["resets"] == 0 and rep["cost_per_tick_us"]["ticks"] == len(rows) - 1
    assert "temperature RMSE" in capsys.readouterr().out
    # the report checks the estimate's sigma against the truth, as the CSV's columns say
    err = _col(rows, "temp_est_c") - _col(rows, "temp_true_c")
    z = np.abs(err) / _col(rows, "temp_est_sigma_k")
    z = z[np.isfinite(z)]
    c = t["estimate_sigma_check"]
    assert c["beyond_2_sigma"] == pytest.approx(np.mean(z > 2.0), abs=2 / len(z))
    assert c["beyond_3_sigma"] == pytest.approx(np.mean(z > 3.0), abs=2 / len(z))
    # the CSV holds temp_est_c to 0.1 mK: a few % of |error| / sigma where both are mK
    assert c["median_abs_z"] == pytest.approx(np.median(z), rel=0.03)
    assert c["beyond_3_sigma"] < 0.01  # not overconfident on this drive


def test_mis_set_cell_learns_resistance_and_keeps_the_temperature(tmp_path):
    _nominal, rows_n, _ = _run(tmp_path, "n")
    rep, rows, _ = _run(tmp_path, "m", "--perturb", "r=1.3,capacity=0.9")
    t = rep["temperature_k"]
    assert t["estimate"]["rmse"] <= 0.1
    assert t["open_loop"]["rmse"] >= 3 * t["estimate"]["rmse"]
    ratio = _col(rows, "r_scale_est") / _col(rows_n, "r_scale_est")
    after_10_min = _col(rows, "time_s") >= 600
    assert np.all(np.abs(ratio[after_10_min] * 1.3 - 1.0) <= 0.02)
    assert rep["perturb"] == {"r": 1.3, "capacity": 0.9, "cooling": 1.0}


def test_realistic_sensor_still_beats_the_sensor(tmp_path):
    rep, rows, _ = _run(
        tmp_path, "real", "--sensor-noise-k", 0.1, "--sensor-offset-k", 0.3, "--sensor-lag-s",
        20, "--dropout-s", "300:360", "--learn-offset-k", 0.5, "--perturb", "r=1.3,capacity=0.9",
    )  # fmt: skip
    t = rep["temperature_k"]
    assert t["estimate"]["rmse"] < t["sensor"]["rmse"]
    assert t["estimate"]["rmse"] < t["open_loop"]["rmse"]
    sensor = _col(rows, "temp_sensor_c")
    assert np.all(np.isnan(sensor[300:361])) and rep["counters"]["temp_sensor_c_missing"] == 61
    assert np.all(np.isfinite(_col(rows, "temp_est_c")))


def test_soc_from_a_wrong_start_with_and_without_the_bms(tmp_path):
    rep, rows, _ = _run(tmp_path, "bms", "--soc-start-error", 10, "--no-plot")
    err = _col(rows, "soc_est_pct") - _col(rows, "soc_true_pct")
    assert abs(err[0]) == pytest.approx(10.0, abs=0.5)
    assert np.all(np.abs(err[60:]) <= 1.0)
    assert rep["soc_pct"]["time_to_1pct_s"] <= 60
    rep_v, rows_v, _ = _run(tmp_path, "v", "--soc-start-error", 10, "--bms-soc", "off", "--no-plot")
    err_v = _col(rows_v, "soc_est_pct") - _col(rows_v, "soc_true_pct")
    assert abs(err_v[-1]) < abs(err_v[0]) / 3  # the voltage alone gets there, slowly
    assert rep_v["soc_pct"]["time_to_1pct_s"] > 60


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--perturb", "r=abc"], "--perturb: r must be a number"),
        (["--perturb", "x=2"], "--perturb: expected r=, capacity= or cooling="),
        (["--perturb", "capacity=-1"], "--perturb: capacity must be > 0"),
        (["--dropout-s", "60"], "--dropout-s: expected A:B"),
        (["--dropout-s", "90:30"], "--dropout-s: expected A:B with A <= B"),
        (["--sensor-step", "-1"], "--sensor-step: must be a finite number >= 0"),
        (["--pack", "5P160S"], "--pack:"),
        (["--soc-start-error", "150"], "--soc-start-error:"),
    ],
)
def test_bad_options_exit_2_with_one_line_naming_the_option(tmp_path, capsys, args, message):
    argv = ["estimate", str(BUS_15C), "--pack", "160S5P", "--out", str(tmp_path / "x"), *args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_bad_config_file_names_the_field(tmp_path, capsys):
    cfg = tmp_path / "est.yaml"
    cfg.write_text("voltage_noise_v: -1\n")
    argv = ["estimate", str(BUS_15C), "--pack", "160S5P", "--out", str(tmp_path / "x")]
    assert main([*argv, "--config", str(cfg)]) == 2
    assert "voltage_noise_v must be > 0" in capsys.readouterr().err
    cfg.write_text("no_such_setting: 1\n")
    assert main([*argv, "--config", str(cfg)]) == 2
    assert "unknown estimator setting(s): no_such_setting" in capsys.readouterr().err


def test_a_factor_far_from_one_warns_which_input_to_check(tmp_path, capsys):
    """The drive's pack given as 160S20P instead of 160S5P: each cell seems to carry a
    quarter of its current, and the filter explains the heat with a resistance factor of
    about 3. The estimate may still be close; the user is told which input to check."""
    out = tmp_path / "wrong-pack"
    argv = ["estimate", str(BUS_15C), "--pack", "160S20P", "--cooling", "0", "--out", str(out),
            "--no-plot"]  # fmt: skip
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "learned resistance factor" in err and "check --cell and --pack (160S20P)" in err
    assert len([line for line in err.splitlines() if "learned" in line]) >= 1
    rep = json.loads((out / BUS_15C.name.removesuffix(".csv.gz") / "report.json").read_text())
    assert not 0.5 < rep["end"]["r_scale"] < 2.0
    _run(tmp_path, "right-pack")
    assert "learned" not in capsys.readouterr().err
