"""`packtherm decode` and `packtherm replay` end to end (log files and the virtual bus)."""

from __future__ import annotations

import json
import threading
import time
import uuid

import can
import numpy as np
import pytest
import yaml
from can_synth import DEFAULT_CONFIG, FOREIGN_CONFIG, encode_drive, load, synthetic_drive, write_log

from packtherm.deploy import bundled
from packtherm.drivers.csv_log import DRIVE_COLUMNS, read_drive_log, read_table
from packtherm.service.cli import main

N_S = 30


@pytest.fixture(scope="module")
def drive():
    return synthetic_drive(n_s=N_S, seed=7)


@pytest.fixture(scope="module")
def logs(tmp_path_factory, drive):
    out = {}
    d = tmp_path_factory.mktemp("logs")
    for name, path in (("default", DEFAULT_CONFIG), ("foreign", FOREIGN_CONFIG)):
        config, db = load(path)
        out[name] = write_log(encode_drive(config, db, drive), d / f"{name}.log")
    return out


def decode(capsys, *args):
    rc = main(["decode", *map(str, args)])
    return rc, capsys.readouterr()


def test_default_and_foreign_logs_give_byte_identical_drive_logs(tmp_path, logs, drive, capsys):
    ours, theirs = tmp_path / "ours.csv", tmp_path / "theirs.csv"
    rc1, out1 = decode(capsys, logs["default"], "--config", DEFAULT_CONFIG, "--out", ours)
    rc2, _ = decode(capsys, logs["foreign"], "--config", FOREIGN_CONFIG, "--out", theirs)
    assert rc1 == rc2 == 0
    assert ours.read_bytes() == theirs.read_bytes()
    assert ours.read_text().splitlines()[0] == ",".join(DRIVE_COLUMNS)
    table = read_table(ours, DRIVE_COLUMNS)
    assert len(table["time_s"]) == N_S + 1
    np.testing.assert_array_equal(table["time_s"], np.arange(N_S + 1))
    np.testing.assert_allclose(table["speed_kmh"][:N_S], drive["speed_kmh"], atol=5e-4)
    np.testing.assert_allclose(table["soc_pct"][:N_S], drive["soc_pct"], atol=5e-5)
    accel = np.r_[0.0, np.diff(table["speed_kmh"]) / 3.6]  # the drive log's backward difference
    np.testing.assert_allclose(table["accel_mps2"], accel, atol=1e-9)
    assert "frames seen" in out1.out and "rejected" in out1.out


def test_unmapped_inputs_are_empty_columns(tmp_path, logs, capsys):
    doc = yaml.safe_load(DEFAULT_CONFIG.read_text())
    doc["can"]["dbc"] = str((DEFAULT_CONFIG.parent / doc["can"]["dbc"]).resolve())
    del doc["signals"]["ambient_c"], doc["signals"]["accel_pedal_pct"]
    cfg = tmp_path / "partial.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    out = tmp_path / "s.csv"
    rc, res = decode(capsys, logs["default"], "--config", cfg, "--out", out, "--json")
    assert rc == 0
    table = read_table(out, DRIVE_COLUMNS, optional_empty=("ambient_c", "accel_pedal_pct"))
    assert np.isnan(table["ambient_c"]).all() and np.isnan(table["accel_pedal_pct"]).all()
    assert np.isfinite(table["speed_kmh"]).all()
    report = json.loads(res.out)
    assert report["rejected"]["unmapped_id"] > 0  # the ambient frame is now unmapped
    assert report["frames_seen"] == report["frames_used"] + sum(report["rejected"].values())
    assert report["valid_samples"]["ambient_c"] == 0


def test_counters_and_stale_periods_reported(tmp_path, drive, capsys):
    config, db = load(DEFAULT_CONFIG)
    frames = encode_drive(config, db, drive, gaps={"temp_c": (10.0, 16.0)})
    frames.insert(
        50, can.Message(timestamp=frames[50].timestamp, arbitration_id=0x7FF, data=b"\x00")
    )
    log = write_log(frames, tmp_path / "gap.log")
    with log.open("a") as f:
        f.write("this is not a candump line\n")
    rc, res = decode(capsys, log, "--config", DEFAULT_CONFIG, "--json")
    report = json.loads(res.out)
    assert rc == 0
    assert report["frames_seen"] == len(frames) and report["rejected"]["unknown_id"] == 1
    assert report["unreadable_log_entries"] == 1
    assert report["stale_periods"]["temp_c"] == 1 and report["stale_periods"]["speed_kmh"] == 0
    assert report["valid_samples"]["temp_c"] == N_S + 1 - 5  # last frame at 9: stale at 11..15


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--config", "nope.yaml"], "nope.yaml: cannot read"),
        (["missing.log", "--config", DEFAULT_CONFIG], "missing.log: no such file"),
        (["x.log", "--interface", "virtual", "--config", DEFAULT_CONFIG], "not both"),
        (["--interface", "socketkan", "--config", DEFAULT_CONFIG], "socketkan"),
        (["--interface", "virtual", "--seconds", "-1", "--config", DEFAULT_CONFIG], "--seconds"),
        (
            ["x.log", "--idle-exit", "1", "--config", DEFAULT_CONFIG],
            "--idle-exit is for a live bus",
        ),
    ],
)
def test_user_errors_are_one_line_exit_2(args, needle, capsys):
    rc, res = decode(capsys, *args)
    assert rc == 2
    err = res.err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_bad_signal_map_names_the_field(tmp_path, logs, capsys):
    doc = yaml.safe_load(FOREIGN_CONFIG.read_text())
    doc["can"]["dbc"] = str(FOREIGN_CONFIG.parent / "foreign.dbc")
    doc["signals"]["temp_c"]["signal"] = "CellTempAverage"
    cfg = tmp_path / "typo.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    rc, res = decode(capsys, logs["foreign"], "--config", cfg)
    assert rc == 2 and "signals.temp_c.signal: no signal 'CellTempAverage'" in res.err


def _wait_for_receivers(channel, n=1):
    from can.interfaces import virtual

    for _ in range(500):
        if len(virtual.channels.get(channel, ())) >= n:
            return
        time.sleep(0.01)
    raise AssertionError("receiver never attached")


def test_live_decode_on_the_virtual_bus_equals_the_log(tmp_path, logs, capsys):
    from_file, live = tmp_path / "file.csv", tmp_path / "live.csv"
    decode(capsys, logs["foreign"], "--config", FOREIGN_CONFIG, "--out", from_file)
    channel = f"live-{uuid.uuid4()}"

    def send():
        _wait_for_receivers(channel)
        with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as bus:
            for msg in can.LogReader(str(logs["foreign"])):
                bus.send(msg)

    threading.Thread(target=send, daemon=True).start()
    rc, res = decode(
        capsys, "--config", FOREIGN_CONFIG, "--interface", "virtual", "--channel", channel,
        "--idle-exit", 0.5, "--seconds", 60, "--out", live, "--json",
    )  # fmt: skip
    assert rc == 0, res.err
    assert f"listening on virtual {channel} (5 mapped IDs)" in res.err
    assert live.read_bytes() == from_file.read_bytes()
    report = json.loads(res.out)
    assert report["bus_episodes"] == 0 and report["rejected"]["unknown_id"] == 0


def test_replay_puts_the_log_on_the_bus(logs, capsys):
    channel = f"replay-{uuid.uuid4()}"
    with can.Bus(interface="virtual", channel=channel) as rx:
        rc = main(
            [
                "replay",
                str(logs["default"]),
                "--interface",
                "virtual",
                "--channel",
                channel,
                "--speed",
                "1000",
            ]
        )
        got = []
        while (msg := rx.recv(0.5)) is not None:
            got.append(msg)
    assert rc == 0
    want = list(can.LogReader(str(logs["default"])))
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (m.arbitration_id, bytes(m.data)) for m in want
    ]
    assert f"replayed {len(want)} frames" in capsys.readouterr().out
    assert (
        main(
            [
                "replay",
                str(logs["default"]),
                "--interface",
                "virtual",
                "--channel",
                channel,
                "--speed",
                "0",
            ]
        )
        == 2
    )


def test_concatenated_logs_decode_into_one_increasing_drive_log(tmp_path, logs, capsys):
    both = tmp_path / "both.log"
    both.write_text(logs["default"].read_text() * 2)  # the second run starts at the same time
    out = tmp_path / "both.csv"
    rc, res = decode(capsys, both, "--config", DEFAULT_CONFIG, "--out", out, "--json")
    report = json.loads(res.out)
    assert rc == 0 and report["timeline_resets"] == 1
    assert report["rejected"]["timestamp_backwards"] == 20  # before the resync
    table = read_table(out, DRIVE_COLUMNS)  # checks time strictly increasing
    assert len(table["time_s"]) >= 2 * N_S


def test_the_bundled_simulated_log_decodes_to_its_drive_log(tmp_path, capsys):
    """Against the simulator's own drive CSV (deploy/logs): every latest input within half a
    DBC step, the mean inputs equal the mean of the frames over (k-1, k], accel likewise."""
    out = tmp_path / "bus.csv"
    log = bundled("logs/bus-route-aggressive-25c.log.gz")
    rc, _ = decode(capsys, log, "--config", DEFAULT_CONFIG, "--out", out)
    assert rc == 0
    truth = read_drive_log(bundled("logs/bus-route-aggressive-25c.drive.csv"))
    got = read_drive_log(out)
    np.testing.assert_array_equal(got["time_s"], truth["time_s"])
    half_step = {
        "speed_kmh": 0.005, "accel_pedal_pct": 0.2, "soc_pct": 0.05, "temp_c": 0.25,
        "ambient_c": 0.016,
    }  # fmt: skip
    for name, tol in half_step.items():
        np.testing.assert_allclose(got[name], truth[name], rtol=0, atol=tol + 1e-9, err_msg=name)
    for name in ("current_a", "voltage_v"):  # 100 ms frames, linear between the 1 Hz rows
        x = truth[name]
        window_mean = np.r_[x[0], 0.45 * x[:-1] + 0.55 * x[1:]]  # frames at k-0.9 .. k
        np.testing.assert_allclose(got[name], window_mean, rtol=0, atol=0.05 + 1e-9, err_msg=name)
        assert np.abs(got[name] - x).max() > 1.0  # so this is not the row value itself
    accel_tol = 2 * 0.005 / 3.6 + 1e-9  # two speed roundings
    np.testing.assert_allclose(got["accel_mps2"], truth["accel_mps2"], rtol=0, atol=accel_tol)


def test_inputs_without_min_max_take_the_dbc_range_and_the_summary_says_so(tmp_path, logs, capsys):
    doc = yaml.safe_load(DEFAULT_CONFIG.read_text())
    doc["can"]["dbc"] = str((DEFAULT_CONFIG.parent / doc["can"]["dbc"]).resolve())
    for name in ("temp_c", "current_a"):
        del doc["signals"][name]["min"], doc["signals"][name]["max"]
    cfg = tmp_path / "no-range.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    ours, theirs = tmp_path / "ours.csv", tmp_path / "theirs.csv"
    rc, res = decode(capsys, logs["default"], "--config", cfg, "--out", ours)
    assert rc == 0, res.err
    line = "valid range from the DBC (no min/max in the config): "
    assert f"{line}current_a -1500 to 1500, temp_c -40 to 87.5\n" in res.out
    rc, res = decode(capsys, logs["default"], "--config", cfg, "--json")
    assert json.loads(res.out)["ranges_from_dbc"] == {
        "current_a": [-1500.0, 1500.0],
        "temp_c": [-40.0, 87.5],
    }
    decode(capsys, logs["default"], "--config", DEFAULT_CONFIG, "--out", theirs)
    assert ours.read_bytes() == theirs.read_bytes()  # the drive's values lie in both ranges
