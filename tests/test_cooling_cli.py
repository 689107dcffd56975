"""`packtherm cooling-sim`: cooling.json follows its schema and holds what the run did; a
user's mistake is one line and exit 2, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from packtherm.deploy import bundled
from packtherm.service.cli import main

SCHEMA = json.loads(
    (Path(__file__).resolve().parents[1] / "docs/schemas/cooling.schema.json").read_text()
)


def _short_drive(tmp_path: Path, seconds: int = 480) -> Path:
    """The bundled aggressive bus drive's first `seconds` (drive-log CSV)."""
    lines = bundled("logs/bus-route-aggressive-25c.drive.csv").read_text().splitlines()
    out = tmp_path / "short.csv"
    out.write_text("\n".join(lines[: seconds + 2]) + "\n")
    return out


def test_cooling_json_follows_its_schema_and_the_plot_is_written(tmp_path, capsys):
    drive = _short_drive(tmp_path)
    out = tmp_path / "out"
    argv = ["cooling-sim", str(drive), "--pack", "160S5P", "--ambient-c", "40", "--start-c",
            "34.3", "--limit-c", "35", "--chiller-kw", "6", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "cooling.json").read_text())
    jsonschema.validate(doc, SCHEMA)
    (entry,) = doc["drives"]
    assert entry["name"] == "short" and entry["ambient_c"] == 40.0
    assert set(entry["controllers"]) == {"thermostat", "precool", "oracle"}
    assert (out / entry["plot"]).stat().st_size > 10_000
    thermo = entry["controllers"]["thermostat"]
    assert thermo["chiller_energy_kwh"] > 0 and thermo["starts"] >= 1  # it had to cool
    assert doc["chiller"]["max_cooling_w"] == 6000.0
    oracle = entry["controllers"]["oracle"]
    assert oracle["kelvin_minutes_above_limit"] <= thermo["kelvin_minutes_above_limit"] + 1e-9
    assert "short: thermostat" in capsys.readouterr().out


def _drive_ending_in_a_charge(tmp_path: Path, drive_s: int = 360, charge_s: int = 240) -> Path:
    """The bundled drive's first `drive_s`, then a 3C terminus charge (-300 A) standing still."""
    lines = bundled("logs/bus-route-aggressive-25c.drive.csv").read_text().splitlines()
    head, rows = lines[0], [r.split(",") for r in lines[1 : drive_s + 2]]
    last = rows[-1]
    for k in range(1, charge_s + 1):
        row = list(last)
        row[0] = f"{float(last[0]) + k:.3f}"
        row[1:5] = ["0.000", "0.0000", "0.00", "-300.000"]
        rows.append(row)
    out = tmp_path / "charge.csv"
    out.write_text("\n".join([head, *(",".join(r) for r in rows)]) + "\n")
    return out


def test_a_timetabled_charge_lets_precool_cool_before_it(tmp_path):
    """Told of the charge 120 s ahead, precool starts the chiller earlier and keeps the
    pack lower through the charge than without the notice (a deterministic run: the
    sensor's noise is seeded)."""
    drive = _drive_ending_in_a_charge(tmp_path)
    runs = {}
    for notice in (0, 120):
        out = tmp_path / f"notice-{notice}"
        argv = ["cooling-sim", str(drive), "--pack", "160S5P", "--ambient-c", "35",
                "--start-c", "32.5", "--limit-c", "35", "--chiller-kw", "8",
                "--controllers", "precool", "--charge-notice-s", str(notice), "--out", str(out)]  # fmt: skip
        assert main(argv) == 0
        doc = json.loads((out / "cooling.json").read_text())
        jsonschema.validate(doc, SCHEMA)
        assert doc["charge_notice_s"] == notice
        runs[notice] = doc["drives"][0]["controllers"]["precool"]
    told, blind = runs[120], runs[0]
    assert told["start_list"] and blind["start_list"]
    assert told["start_list"][0]["time_s"] < blind["start_list"][0]["time_s"]
    assert told["peak_c"] < blind["peak_c"]
    assert told["kelvin_minutes_above_limit"] <= blind["kelvin_minutes_above_limit"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--pack", "160X5"], "--pack: pack layout must look like '160S20P'"),
        (["--controllers", "thermostat,pid"], "--controllers must name some of"),
        (["--chiller-kw", "0"], "--chiller-kw must be within 1..100 kW"),
        (["--plant-cell", "/no/cell.yaml"], "no such file: /no/cell.yaml"),
        (["--set", "sigma_margin"], "--set must look like section.key=value"),
        (["--sensor-lag-s", "-1"], "--sensor-lag-s must be within 0..600"),
        (["--charge-notice-s", "-5"], "--charge-notice-s must be within 0..3600"),
        (["--set", "precool.sigma_margin=-1"], "precool.sigma_margin"),
    ],
)
def test_bad_arguments_one_line_exit_2(tmp_path, capsys, args, message):
    drive = _short_drive(tmp_path, 30)
    assert main(["cooling-sim", str(drive), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and "Traceback" not in err


def test_a_missing_drive_is_one_line_exit_2(tmp_path, capsys):
    assert main(["cooling-sim", str(tmp_path / "nope.csv"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"packtherm cooling-sim: error: no such file: {tmp_path / 'nope.csv'}"


def test_a_drive_log_without_current_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_kmh\n0,0\n1,1\n")
    assert main(["cooling-sim", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "bad.csv" in err


def test_precool_runs_the_services_pipeline_told_the_chillers_cooling(monkeypatch):
    """The precool controller ticks `Pipeline` itself, passes it the coolant's removal of
    the last tick, and commands what the advice asks."""
    import numpy as np

    from packtherm.deploy import PLANT_CELL
    from packtherm.drivers.cell_file import load_cell_parameters
    from packtherm.models.cell.tecm import PackLayout, Tecm
    from packtherm.models.cooling.chiller import ChillerSpec
    from packtherm.models.cooling.loop import (
        VEHICLE_SENSOR,
        CoolingCase,
        DriveLoad,
        run_closed_loop,
    )
    from packtherm.service.offline.cooling_precool import PrecoolController, precool_config
    from packtherm.service.onboard.pipeline import Pipeline

    seen: list[tuple[float, float]] = []
    real_tick = Pipeline.tick

    def spy(self, sample, dt_s=1.0, forecast=True, cooling_w=0.0, plan=None):
        result = real_tick(self, sample, dt_s, forecast, cooling_w, plan)
        asked = result.advice.cooling_power_w if result.advice is not None else 0.0
        seen.append((cooling_w, asked))
        return result

    monkeypatch.setattr(Pipeline, "tick", spy)
    pack, spec = PackLayout(160, 5), ChillerSpec()
    tecm = Tecm(load_cell_parameters(bundled(PLANT_CELL)), pack, 0.1)
    n = 300
    t = np.arange(n, dtype=float)
    load = DriveLoad(t, np.full(n, 300.0), np.zeros(n), np.zeros(n), 0.8)
    ctrl = PrecoolController(precool_config(pack, 0.1, 35.0, spec, VEHICLE_SENSOR))
    trace = run_closed_loop(tecm, spec, load, CoolingCase(40.0, 34.0, 35.0), ctrl)
    assert len(seen) == n - 1
    told = np.array([c for c, _ in seen])
    np.testing.assert_array_equal(told, trace.delivered_w[:-1])  # the last tick's removal
    np.testing.assert_array_equal([a for _, a in seen], trace.command_w[1:])
    assert trace.delivered_w.max() > 1000.0  # it did cool
