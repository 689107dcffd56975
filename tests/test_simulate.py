"""`packtherm simulate` end to end: outputs, determinism, CAN log = CSV, bad arguments,
and the heating the driving style causes."""

import gzip
from functools import cache

import can
import cantools
import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.can_log import DEFAULT_SIGNAL_COLUMNS
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import read_drive_log
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.drive.driver import PROFILES
from packtherm.models.drive.simulation import run_drive
from packtherm.service.cli import main

SHORT = ["--route-scale", "0.15"]  # ~1.1 km: a few stops in each district
CSV_DECIMALS = {"speed_kmh": 3, "accel_pedal_pct": 2, "current_a": 3, "voltage_v": 3,
                "soc_pct": 4, "temp_c": 4, "ambient_c": 3}  # fmt: skip


def _simulate(out, *extra):
    return main(["simulate", "--cycle", "bus-route", "--driver", "aggressive", "--out", str(out),
                 *SHORT, *extra])  # fmt: skip


def test_writes_the_three_files_and_a_summary(tmp_path, capsys):
    assert _simulate(tmp_path) == 0
    for name in ("drive.csv", "can.log", "drive.png"):
        assert (tmp_path / name).stat().st_size > 0
    log = read_drive_log(tmp_path / "drive.csv")
    assert np.all(np.diff(log["time_s"]) == 1.0)  # 1 Hz
    assert log["soc_pct"][0] == 90.0 and log["ambient_c"][0] == 25.0
    line = capsys.readouterr().out.strip()
    assert "\n" not in line and "km" in line and "kWh/km" in line and "rise" in line
    assert (tmp_path / "drive.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_seed_same_csv_other_seed_other_csv(tmp_path):
    for name, seed in (("a", "4"), ("b", "4"), ("c", "5")):
        assert _simulate(tmp_path / name, "--seed", seed) == 0
    a, b, c = ((tmp_path / n / "drive.csv").read_bytes() for n in "abc")
    assert a == b
    assert a != c
    assert (tmp_path / "a" / "can.log").read_bytes() == (tmp_path / "b" / "can.log").read_bytes()


def test_can_log_decodes_to_drive_csv(tmp_path):
    assert _simulate(tmp_path, "--charging", "60", "--soc", "0.5") == 0
    log = read_drive_log(tmp_path / "drive.csv")
    db = cantools.database.load_file(str(bundled("can/packtherm.dbc")))
    by_signal: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for msg in can.LogReader(str(tmp_path / "can.log")):
        m = db.get_message_by_frame_id(msg.arbitration_id)
        for sig, value in m.decode(msg.data).items():
            by_signal.setdefault((m.name, sig), []).append((msg.timestamp - 1.7e9, float(value)))
    checked = set()
    for (message, sig_name), samples in by_signal.items():
        column = DEFAULT_SIGNAL_COLUMNS[message].get(sig_name)
        if column not in log:
            continue  # alive counters, brake pedal (not a drive-log column)
        t, v = np.array(samples).T
        sig = db.get_message_by_name(message).get_signal_by_name(sig_name)
        on_second = np.isclose(t, np.round(t))  # frames at the CSV's sample times
        want = np.clip(log[column][np.round(t[on_second]).astype(int)], sig.minimum, sig.maximum)
        tol = sig.scale / 2 + 0.5 * 10.0 ** -CSV_DECIMALS[column] + 1e-9
        assert np.max(np.abs(v[on_second] - want)) <= tol, f"{message}.{sig_name}"
        checked.add(column)
    assert checked == set(CSV_DECIMALS)
    assert np.min(log["current_a"]) < -500  # the charge at the terminus is in the log


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--cycle", "wltp"], "--cycle must be one of nedc, bus-route, got 'wltp'"),
        (["--soc", "1.2"], "--soc must be between 0 and 1, got 1.2"),
        (["--driver", "E"], "--driver must be one of"),
        (["--vehicle", "/no/such/bus.yaml"], "--vehicle: no such file /no/such/bus.yaml"),
        (["--cell", "/no/cell.yaml"], "--cell: no such file"),
        (["--cooling", "-1"], "--cooling must be >= 0"),
        (["--cycle", "nedc", "--charging"], "--charging needs --cycle bus-route"),
    ],
)
def test_bad_arguments_one_line_exit_2(tmp_path, capsys, args, message):
    assert main(["simulate", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err


def test_bad_vehicle_file_names_the_field(tmp_path, capsys):
    bad = tmp_path / "bus.yaml"
    bad.write_text(
        bundled("vehicles/city-bus.yaml").read_text().replace("mass_kg: 10500", "mass_kg: -5")
    )
    assert main(["simulate", "--out", str(tmp_path), "--vehicle", str(bad)]) == 2
    assert "body.mass_kg" in capsys.readouterr().err


@cache
def _drive(driver: str, charging_s: float = 0.0, soc: float = 0.9):
    vehicle = load_vehicle(bundled("vehicles/city-bus.yaml"))
    tecm = Tecm(load_cell_parameters(bundled("cells/lfp-20ah.yaml")), PackLayout(160, 20))
    result, _ = run_drive("bus-route", PROFILES[driver], vehicle, tecm, soc, 25.0, seed=2,
                          route_scale=0.5, charging_s=charging_s)  # fmt: skip
    return result


def test_aggressive_heats_faster_than_gentle():
    # from SOC 0.6: near 0.9 this LFP cell's discharge is endothermic (dOCV/dT +0.1 mV/K,
    # as the physics reference's), and a gentle drive below 1C cools the cell slightly
    gentle, aggressive = _drive("gentle", soc=0.6), _drive("aggressive", soc=0.6)
    assert gentle.distance_km == pytest.approx(aggressive.distance_km, abs=0.01)  # same route
    rise = {k: r.table["temp_c"][-1] - 25.0 for k, r in (("g", gentle), ("a", aggressive))}
    assert rise["a"] > 1.2 * rise["g"] > 0
    rate = {k: rise[k] / r.table["time_s"][-1] for k, r in (("g", gentle), ("a", aggressive))}
    assert rate["a"] > 1.5 * rate["g"]
    peak = {k: r.table["pack_heat_w"].max() for k, r in (("g", gentle), ("a", aggressive))}
    assert peak["a"] > 2.0 * peak["g"]


def test_opportunity_charging_is_where_heat_peaks():
    r = _drive("aggressive", charging_s=240.0, soc=0.6)
    heat = r.table["pack_heat_w"]
    assert r.charging.sum() == pytest.approx(240, abs=2)
    assert heat[r.charging].max() > heat[~r.charging].max()
    # 2C = 800 A into the pack, less the ~10 A the 5 kW auxiliaries draw meanwhile
    assert -800 < r.table["current_a"][r.charging].min() < -780
    soc = r.table["soc_pct"]
    assert soc[-1] > soc[np.argmax(r.charging)]  # charge went in


def test_bundled_log_is_what_its_documented_command_makes(tmp_path):
    """deploy/logs/README.md's command must reproduce the bundled log (else regenerate it)."""
    bundled_log = bundled("logs/bus-route-aggressive-25c.log.gz")
    args = ["simulate", "--cycle", "bus-route", "--driver", "aggressive", "--ambient", "25",
            "--soc", "0.6", "--seed", "1", "--charging", "300", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    fresh = (tmp_path / "can.log").read_bytes()
    assert gzip.decompress(bundled_log.read_bytes()) == fresh, (
        "regenerate: see deploy/logs/README.md"
    )
    assert (tmp_path / "drive.csv").read_bytes() == bundled(
        "logs/bus-route-aggressive-25c.drive.csv"
    ).read_bytes()
    msgs = list(can.LogReader(str(bundled_log)))
    minutes = (msgs[-1].timestamp - msgs[0].timestamp) / 60
    assert 20 <= minutes <= 30


def test_bundled_log_holds_the_documented_drive():
    """What deploy/logs/README.md says the bundled log is: every DBC message at its cycle
    time, an aggressive bus drive from SOC 60 % at 25 degC, and a 2C terminus charge."""
    db = cantools.database.load_file(str(bundled("can/packtherm.dbc")))
    msgs = list(can.LogReader(str(bundled("logs/bus-route-aggressive-25c.log.gz"))))
    span_s = msgs[-1].timestamp - msgs[0].timestamp
    assert msgs[0].timestamp == pytest.approx(1.7e9)
    counts: dict[int, int] = {}
    for m in msgs:
        counts[m.arbitration_id] = counts.get(m.arbitration_id, 0) + 1
    assert set(counts) == {m.frame_id for m in db.messages}
    for message in db.messages:  # frames at the DBC's cycle time over the whole span
        assert counts[message.frame_id] == pytest.approx(span_s * 1000 / message.cycle_time, abs=2)
    decoded = [(m.timestamp, db.decode_message(m.arbitration_id, m.data)) for m in msgs]
    current = np.array([v["PackCurrent"] for _, v in decoded if "PackCurrent" in v])
    soc = np.array([v["SOC"] for _, v in decoded if "SOC" in v])
    temp = np.array([v["CellTempMean"] for _, v in decoded if "CellTempMean" in v])
    speed = np.array([v["VehicleSpeed"] for _, v in decoded if "VehicleSpeed" in v])
    ambient = np.array([v["AmbientAirTemp"] for _, v in decoded if "AmbientAirTemp" in v])
    assert soc[0] == pytest.approx(60.0, abs=0.1) and np.allclose(ambient, 25.0, atol=0.04)
    assert temp[0] == 25.0 and temp.max() > temp[0]  # the drive heats the pack
    assert speed.max() > 40.0 and np.mean(speed < 1.0) > 0.1  # a bus route: stops and runs
    pack_2c_a = 2 * 20.0 * 20  # 160S20P of 20 Ah cells
    charging = current < -0.9 * pack_2c_a
    assert 250 <= charging.sum() * 0.1 <= 300  # the 300 s terminus charge, tapering near its end
    assert soc[-1] > soc[np.argmin(soc)] + 5  # SOC climbs back while charging
