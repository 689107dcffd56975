"""CAN log writer: the DBC and config agree, frames come at the DBC cycle times, and
decoding the log with cantools gives the drive table back within each signal's step."""

from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml

from packtherm.deploy import bundled
from packtherm.drivers.can_log import (
    DEFAULT_SIGNAL_COLUMNS,
    CanLogError,
    encode_frames,
    frame_times_s,
    write_can_log,
)

DBC = bundled("can/packtherm.dbc")
CONFIG = bundled("config/default.yaml")


def _db():
    return cantools.database.load_file(str(DBC))


def _table(n: int = 31):
    t = np.arange(float(n))
    return {
        "time_s": t,
        "speed_kmh": 30 + 20 * np.sin(t / 5),
        "accel_mps2": np.cos(t / 5),
        "accel_pedal_pct": np.clip(60 * np.sin(t / 3), 0, None),
        "current_a": 300 * np.sin(t / 4),
        "voltage_v": 520 - 0.05 * 300 * np.sin(t / 4),
        "soc_pct": 90 - 0.01 * t,
        "temp_c": 25 + 0.1 * t,
        "ambient_c": np.full(n, 31.3),
    }


def _decode(path: Path):
    db = _db()
    out: dict[tuple[str, str], tuple[list[float], list[float]]] = {}
    for msg in can.LogReader(str(path)):
        m = db.get_message_by_frame_id(msg.arbitration_id)
        for sig, value in m.decode(msg.data).items():
            ts, vs = out.setdefault((m.name, sig), ([], []))
            ts.append(msg.timestamp)
            vs.append(float(value))
    return {k: (np.array(t), np.array(v)) for k, (t, v) in out.items()}


def test_dbc_is_what_a_bus_carries():
    db = _db()
    for m in db.messages:
        assert not m.is_extended_frame and m.frame_id < 0x800  # 11-bit identifiers
        assert m.cycle_time, f"{m.name} has no GenMsgCycleTime"
    cycle = {m.name: m.cycle_time for m in db.messages}
    assert 10 <= cycle["VCU_Drive"] <= 100
    assert cycle["BMS_PackStatus"] == 100 and cycle["BMS_SOC"] == 1000
    assert cycle["BMS_CellTemp"] == 1000 and cycle["CCU_Ambient"] == 1000
    current = db.get_message_by_name("BMS_PackStatus").get_signal_by_name("PackCurrent")
    assert current.is_signed and current.minimum < 0 < current.maximum
    temps = db.get_message_by_name("BMS_CellTemp")
    assert {s.name for s in temps.signals} == {"CellTempMax", "CellTempMin", "CellTempMean"}
    assert all(s.scale in (0.5, 1.0) for s in temps.signals)


def test_default_config_points_at_real_dbc_signals():
    cfg = yaml.safe_load(CONFIG.read_text())
    assert {"vehicle_id", "can", "sampler", "signals"} <= set(cfg)  # + the service's sections
    db = cantools.database.load_file(str((CONFIG.parent / cfg["can"]["dbc"]).resolve()))
    assert set(cfg["signals"]) == {
        "speed_kmh", "accel_pedal_pct", "current_a", "voltage_v", "soc_pct", "temp_c", "ambient_c",
    }  # fmt: skip
    for column, entry in cfg["signals"].items():
        sig = db.get_message_by_name(entry["message"]).get_signal_by_name(entry["signal"])
        assert entry.get("sample", "latest") in ("latest", "mean")
        # the config's column is what the writer encodes into that signal
        assert DEFAULT_SIGNAL_COLUMNS[entry["message"]][sig.name] == column
    assert cfg["signals"]["temp_c"]["signal"] == "CellTempMean"


def test_frame_times():
    t = np.arange(0.0, 5.0)
    assert len(frame_times_s(t, 50)) == 81
    assert len(frame_times_s(t, 1000)) == 5
    np.testing.assert_allclose(np.diff(frame_times_s(t, 100)), 0.1)


def test_round_trip_within_quantisation(tmp_path):
    table = _table()
    n = write_can_log(table, DBC, tmp_path / "can.log", start_unix_s=1.7e9)
    decoded = _decode(tmp_path / "can.log")
    db = _db()
    assert n == sum(len(v[0]) for k, v in decoded.items() if k[1] in ("VehicleSpeed", "PackCurrent",
                    "SOC", "CellTempMax", "AmbientAirTemp"))  # fmt: skip
    for message, columns in DEFAULT_SIGNAL_COLUMNS.items():
        m = db.get_message_by_name(message)
        for sig_name, column in columns.items():
            ts, vs = decoded[(message, sig_name)]
            t = ts - 1.7e9
            assert len(t) == 30 * 1000 // m.cycle_time + 1
            np.testing.assert_allclose(np.diff(t), m.cycle_time / 1000, atol=2e-6)
            sig = m.get_signal_by_name(sig_name)
            want = np.interp(t, table["time_s"], table.get(column, np.zeros_like(table["time_s"])))
            want = np.clip(want, sig.minimum, sig.maximum)
            assert np.max(np.abs(vs - want)) <= sig.scale / 2 + 1e-9, f"{message}.{sig_name}"


def test_alive_counters_and_channel(tmp_path):
    write_can_log(_table(), DBC, tmp_path / "can.log", channel="can1")
    msgs = list(can.LogReader(str(tmp_path / "can.log")))
    assert {m.channel for m in msgs} == {"can1"}
    counter = _decode(tmp_path / "can.log")[("VCU_Drive", "VCU_AliveCounter")][1]
    np.testing.assert_array_equal(counter, np.arange(len(counter)) % 16)
    times = [m.timestamp for m in msgs]
    assert times == sorted(times)


def test_out_of_range_values_are_clipped(tmp_path):
    table = _table(3)
    table["current_a"] = np.array([-5000.0, 0.0, 5000.0])
    write_can_log(table, DBC, tmp_path / "can.log")
    vs = _decode(tmp_path / "can.log")[("BMS_PackStatus", "PackCurrent")][1]
    assert vs.min() == -1500.0 and vs.max() == 1500.0


def test_gz_log_reads_back_the_same(tmp_path):
    table = _table(6)
    write_can_log(table, DBC, tmp_path / "can.log")
    write_can_log(table, DBC, tmp_path / "can.log.gz")
    plain = list(can.LogReader(str(tmp_path / "can.log")))
    packed = list(can.LogReader(str(tmp_path / "can.log.gz")))
    assert len(plain) == len(packed) > 0
    for a, b in zip(plain, packed, strict=True):
        assert a.equals(b)


def test_errors_name_the_problem(tmp_path):
    table = _table(3)
    del table["soc_pct"]
    with pytest.raises(CanLogError, match="soc_pct"):
        write_can_log(table, DBC, tmp_path / "x.log")
    assert not (tmp_path / "x.log").exists()  # checked before the file is opened
    with pytest.raises(CanLogError, match="NoSuchMsg"):
        list(encode_frames(_table(3), _db(), {"NoSuchMsg": {}}))
    bad = _table(3)
    bad["time_s"] = np.array([0.0, 0.0, 1.0])
    with pytest.raises(CanLogError, match="time_s"):
        list(encode_frames(bad, _db()))
