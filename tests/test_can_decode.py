"""DBC decoding by configuration: foreign DBC equivalence, rejection counters, fuzz, config errors."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml
from can_synth import DEFAULT_CONFIG, FOREIGN_CONFIG, PERIOD_S, encode_drive, load, synthetic_drive
from hypothesis import given, settings
from hypothesis import strategies as st

from packtherm.drivers.can_decode import REASONS, Decoder, load_dbc
from packtherm.drivers.signal_map import (
    SignalMapError,
    SignalSpec,
    check_against_dbc,
    load_can_config,
    parse_can_config,
)
from packtherm.models.vehicle_inputs import OPTIONAL_INPUTS, VEHICLE_INPUTS
from packtherm.service.onboard.sampler import Sampler, ingest


def decode_frames(config_path: Path, frames: list[can.Message]):
    config, db = load(config_path)
    sampler = Sampler(config.signals, config.stale_after_s)
    decoder = Decoder(db, config.signals, sampler.add)
    return ingest(((m.timestamp, m) for m in frames), decoder, sampler), decoder


def test_foreign_dbc_gives_the_same_samples_as_the_default_dbc():
    drive = synthetic_drive(n_s=40)
    results = {}
    for path in (DEFAULT_CONFIG, FOREIGN_CONFIG):
        config, db = load(path)
        frames = encode_drive(config, db, drive)
        samples, decoder = decode_frames(path, frames)
        assert decoder.frames_used == decoder.frames_seen == len(frames)
        results[path] = samples
    ours, theirs = results[DEFAULT_CONFIG], results[FOREIGN_CONFIG]
    # the foreign bus really is different: other IDs, byte order, sign, units
    config, db = load(FOREIGN_CONFIG)
    assert {m.frame_id for m in db.messages}.isdisjoint({192, 416, 928, 929, 1008})
    assert all(s.byte_order == "big_endian" for m in db.messages for s in m.signals)
    assert config.signals["current_a"].scale == -1.0
    assert len(ours) == len(theirs) == 41
    for a, b in zip(ours, theirs, strict=True):
        assert a.time_s == b.time_s
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_allclose(a.value, b.value, rtol=0, atol=1e-9)
        assert a.current_rms_a == pytest.approx(b.current_rms_a, abs=1e-9)


def test_samples_follow_the_drive():
    """Latest inputs equal the drive row of that second; mean inputs average the window."""
    drive = synthetic_drive(n_s=20, seed=3)
    config, db = load(FOREIGN_CONFIG)
    samples, _ = decode_frames(FOREIGN_CONFIG, encode_drive(config, db, drive))
    cur = VEHICLE_INPUTS.index("current_a")
    mapped = [VEHICLE_INPUTS.index(n) for n in config.signals]
    for k, s in enumerate(samples[:20]):
        assert s.valid[mapped].all() and not np.delete(s.valid, mapped).any()
        for i, name in enumerate(VEHICLE_INPUTS):
            if name in config.signals and config.signals[name].sample == "latest":
                assert s.value[i] == pytest.approx(drive[name][k], abs=1e-9), (k, name)
        # current at 10 Hz: window (k-1, k] holds 9 frames of row k-1 and the one at k
        window = (
            [drive["current_a"][k]]
            if k == 0
            else 9 * [drive["current_a"][k - 1]] + [drive["current_a"][k]]
        )
        assert PERIOD_S["current_a"] == 0.1
        assert s.value[cur] == pytest.approx(np.mean(window), abs=1e-9)
        assert s.current_rms_a == pytest.approx(math.sqrt(np.mean(np.square(window))), abs=1e-9)


def frame(arb, data, ts, ext=False, **kw):
    return can.Message(timestamp=ts, arbitration_id=arb, is_extended_id=ext, data=data, **kw)


def test_every_unusable_frame_is_counted_by_reason():
    config, db = load(FOREIGN_CONFIG)
    tms = db.get_message_by_name("TMS_Temps")
    bmu = db.get_message_by_name("BMU_PackElec")
    good = bmu.encode(
        {"PackCurrent_DchgNeg": -100, "PackVoltage": 600, "IsolationOk": 1, "BMU_Checksum": 0}
    )
    huge = bmu.encode(
        {"PackCurrent_DchgNeg": -1600, "PackVoltage": 1200, "IsolationOk": 1, "BMU_Checksum": 0}
    )
    coolant = tms.encode({"TempMux": 1, "CoolantInlet_K": 300, "CoolantOutlet_K": 300})
    ambient_nan = np.array([math.nan], dtype=">f8").tobytes()
    got = []
    decoder = Decoder(db, config.signals, lambda i, t, v: got.append((VEHICLE_INPUTS[i], t, v)))
    frames = [
        frame(bmu.frame_id, good, 10.0, ext=True),  # used
        frame(0x123, b"\x00" * 8, 10.1),  # unknown_id
        frame(db.get_message_by_name("BMU_Energy").frame_id + 1, b"", 10.1, ext=True),  # unknown_id
        frame(bmu.frame_id, good, 10.1, ext=False),  # 11-bit with a 29-bit mapped ID: unknown_id
        frame(bmu.frame_id, good[:7], 10.2, ext=True),  # wrong_dlc
        frame(bmu.frame_id, huge, 10.3, ext=True),  # out_of_range (both values)
        frame(933, ambient_nan, 10.4),  # out_of_range (NaN)
        frame(tms.frame_id, coolant, 10.5),  # no_mapped_signal (other multiplexer branch)
        frame(tms.frame_id, b"\x07" + bytes(7), 10.6),  # decode_error: unknown multiplexer id
        frame(bmu.frame_id, good, 10.55, ext=True),  # timestamp_backwards
        frame(bmu.frame_id, good, math.nan, ext=True),  # bad_timestamp
        frame(bmu.frame_id, good, math.inf, ext=True),  # bad_timestamp
        can.Message(timestamp=10.7, is_error_frame=True),  # error_frame
        frame(bmu.frame_id, None, 10.8, ext=True, is_remote_frame=True, dlc=8),  # remote_frame
        frame(bmu.frame_id, good, 10.9, ext=True),  # used
    ]
    for m in frames:
        decoder.feed(m.timestamp, m)
    c = decoder.counters()
    assert c["frames_seen"] == len(frames)
    assert c["frames_used"] == 2
    assert c["rejected"] == {
        "bad_timestamp": 2,
        "timestamp_backwards": 1,
        "timestamp_ahead": 0,
        "error_frame": 1,
        "remote_frame": 1,
        "unknown_id": 3,
        "unmapped_id": 0,
        "wrong_dlc": 1,
        "decode_error": 1,
        "no_mapped_signal": 1,
        "out_of_range": 2,
    }
    assert c["values_out_of_range"]["current_a"] == 1 and c["values_out_of_range"]["ambient_c"] == 1
    assert c["values_out_of_range"]["voltage_v"] == 1
    assert c["frames_seen"] == c["frames_used"] + sum(c["rejected"].values())
    # discharge-negative on the bus, discharge-positive inside
    assert got[0] == ("current_a", 10.0, pytest.approx(100.0))
    assert got[1] == ("voltage_v", 10.0, pytest.approx(600.0))


def test_unmapped_id_is_told_apart_from_unknown():
    config, db = load(DEFAULT_CONFIG)
    signals = {k: v for k, v in config.signals.items() if k != "ambient_c"}
    decoder = Decoder(db, signals, lambda *a: None)
    decoder.feed(1.0, frame(1008, bytes(8), 1.0))
    decoder.feed(1.0, frame(1009, bytes(8), 1.0))
    assert decoder.rejected["unmapped_id"] == 1 and decoder.rejected["unknown_id"] == 1
    assert 1008 not in {f["can_id"] for f in decoder.can_filters()}


def test_can_filters_pass_exactly_the_mapped_ids():
    config, db = load(FOREIGN_CONFIG)
    filters = Decoder(db, config.signals, lambda *a: None).can_filters()
    want = {
        (
            db.get_message_by_name(s.message).frame_id,
            db.get_message_by_name(s.message).is_extended_frame,
        )
        for s in config.signals.values()
    }
    assert {(f["can_id"], f["extended"]) for f in filters} == want
    for f in filters:
        assert f["can_mask"] == (0x1FFFFFFF if f["extended"] else 0x7FF)


# --- fuzz -----------------------------------------------------------------------------


def _mapped_ids(path):
    config, db = load(path)
    return [
        (
            db.get_message_by_name(s.message).frame_id,
            db.get_message_by_name(s.message).is_extended_frame,
        )
        for s in config.signals.values()
    ]


MAPPED = _mapped_ids(DEFAULT_CONFIG) + _mapped_ids(FOREIGN_CONFIG)
any_id = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.just(False)),
    st.tuples(st.integers(0, 0x1FFFFFFF), st.just(True)),
    st.sampled_from(MAPPED),
)
timestamps = st.one_of(
    st.floats(1.7e9, 1.7e9 + 100),
    st.floats(allow_nan=True, allow_infinity=True),
)
payloads = st.one_of(  # mostly the DBC lengths (8 and 4), so decoding is exercised
    st.binary(min_size=8, max_size=8), st.binary(min_size=4, max_size=4), st.binary(max_size=64)
)
frames_st = st.lists(st.tuples(any_id, payloads, timestamps, st.booleans()), max_size=60)


@pytest.mark.parametrize("path", [DEFAULT_CONFIG, FOREIGN_CONFIG], ids=["default", "foreign"])
@settings(max_examples=150, deadline=None)
@given(frames=frames_st)
def test_fuzz_frames_never_raise_and_counters_add_up(path, frames):
    config, db = load(path)
    sampler = Sampler(config.signals, config.stale_after_s)
    decoder = Decoder(db, config.signals, sampler.add)
    for (arb, ext), data, ts, remote in sorted(frames, key=lambda f: f[2] if f[2] == f[2] else 0):
        is_fd = len(data) > 8
        msg = can.Message(
            timestamp=ts, arbitration_id=arb, is_extended_id=ext, data=data, is_fd=is_fd,
            is_remote_frame=remote and not is_fd, check=False,
        )  # fmt: skip
        decoder.feed(ts, msg)
    sampler.flush()
    samples = sampler.take()
    c = decoder.counters()
    assert c["frames_seen"] == len(frames)
    assert c["frames_seen"] == c["frames_used"] + sum(c["rejected"].values())
    assert set(c["rejected"]) == set(REASONS)
    times = [s.time_s for s in samples]
    assert all(b > a for a, b in itertools.pairwise(times))
    for s in samples:  # a valid value is always inside its configured range
        for i, name in enumerate(VEHICLE_INPUTS):
            if s.valid[i]:
                spec = config.signals[name]
                assert spec.min <= s.value[i] <= spec.max


# --- configuration errors -------------------------------------------------------------


def _doc():
    return yaml.safe_load(FOREIGN_CONFIG.read_text())


@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (lambda d: d.pop("vehicle_id"), "vehicle_id", "missing"),
        (lambda d: d["can"].pop("interface"), "can.interface", "None"),
        (lambda d: d["can"].update(dbc="nope.dbc"), "can.dbc", "nope.dbc"),
        (lambda d: d["sampler"].update(stale_after_s=0), "sampler.stale_after_s", "0"),
        (lambda d: d["sampler"].update(stale_s=1), "sampler.stale_s", "unknown key"),
        (
            lambda d: d["signals"].update(coolant_c=d["signals"]["temp_c"]),
            "signals.coolant_c",
            "unknown input",
        ),
        (lambda d: d["signals"]["current_a"].update(max=-2000), "signals.current_a.max", "-2000"),
        (lambda d: d["signals"]["current_a"].update(scale="x"), "signals.current_a.scale", "'x'"),
        (lambda d: d["signals"]["current_a"].update(scale=0), "signals.current_a.scale", "0"),
        (
            lambda d: d["signals"]["soc_pct"].update(sample="median"),
            "signals.soc_pct.sample",
            "median",
        ),
        (lambda d: d["signals"]["soc_pct"].update(unit="%"), "signals.soc_pct.unit", "unknown key"),
        (
            lambda d: d["signals"]["soc_pct"].update(offset=math.nan),
            "signals.soc_pct.offset",
            "nan",
        ),
        (lambda d: d.update(signals={}), "signals", "maps no input"),
    ],
)
def test_config_errors_name_the_field_and_value(edit, field, value):
    doc = _doc()
    edit(doc)
    with pytest.raises(SignalMapError) as err:
        parse_can_config(doc, FOREIGN_CONFIG)
    msg = str(err.value)
    assert f"{FOREIGN_CONFIG}: {field}:" in msg and value in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("message", "BMU_Nope", "signals.current_a.message"),
        ("signal", "Nope", "signals.current_a.signal"),
    ],
)
def test_config_checked_against_the_dbc(key, value, field):
    doc = _doc()
    doc["signals"]["current_a"][key] = value
    config = parse_can_config(doc, FOREIGN_CONFIG)
    with pytest.raises(SignalMapError, match=rf"{field}: no {key} '{value}'"):
        check_against_dbc(config.signals, load_dbc(config.dbc_path), "foreign.yaml", "foreign.dbc")


def test_config_passes_unknown_can_keys_to_python_can_and_resolves_the_dbc():
    config = load_can_config(FOREIGN_CONFIG)
    assert config.bus_options == {"bitrate": 250000}
    assert config.dbc_path == (FOREIGN_CONFIG.parent / "foreign.dbc").resolve()
    # no chiller, no timetable
    assert list(config.signals) == [n for n in VEHICLE_INPUTS if n not in OPTIONAL_INPUTS]


def test_bad_yaml_and_bad_dbc_are_one_line_errors(tmp_path):
    bad = tmp_path / "c.yaml"
    bad.write_text("vehicle_id: [unclosed\n")
    with pytest.raises(SignalMapError, match="not valid YAML"):
        load_can_config(bad)
    dbc = tmp_path / "x.dbc"
    dbc.write_text("BO_ nonsense\n")
    with pytest.raises(SignalMapError, match=r"x\.dbc: not a valid DBC"):
        load_dbc(dbc)


def test_a_clock_step_back_is_adopted_after_resync_after_frames():
    config, db = load(DEFAULT_CONFIG)
    soc = db.get_message_by_name("BMS_SOC")
    resets = []
    got = []
    decoder = Decoder(
        db, config.signals, lambda i, t, v: got.append(t), resync_after=5,
        on_timeline_reset=lambda old, new: resets.append((old, new)),
    )  # fmt: skip
    times = [100.0 + 0.1 * k for k in range(10)]  # then the clock steps back 60 s
    times += [40.9 + 0.1 * k for k in range(10)]
    times += [1e10]  # one garbage time far ahead: refused, the good frames after it go on
    times += [42.0 + 0.1 * k for k in range(10)]
    times += [5000.0 + 0.1 * k for k in range(10)]  # a silence of 80 minutes: believed
    for t in times:  # after resync_after frames say so
        decoder.feed(t, frame(soc.frame_id, soc.encode({"SOC": 50}), t))
    assert resets == [(pytest.approx(100.9), pytest.approx(41.3))]
    assert decoder.timeline_resets == 1
    assert decoder.rejected["timestamp_backwards"] == 5
    assert decoder.rejected["timestamp_ahead"] == 1 + 5
    refused = [*times[10:15], 1e10, *times[31:36]]
    assert got == [t for t in times if t not in refused]


def test_isolated_backwards_frames_do_not_reset_the_timeline():
    config, db = load(DEFAULT_CONFIG)
    soc = db.get_message_by_name("BMS_SOC")
    decoder = Decoder(db, config.signals, lambda *a: None, resync_after=3)
    for t in [1.0, 2.0, 1.5, 3.0, 2.5, 2.6, 4.0, 3.9, 3.8, 5.0]:
        decoder.feed(t, frame(soc.frame_id, soc.encode({"SOC": 50}), t))
    assert decoder.timeline_resets == 0 and decoder.rejected["timestamp_backwards"] == 5


# --- min/max default to the DBC's range --------------------------------------


def test_min_and_max_default_to_the_dbc_range_with_scale_and_offset_applied():
    doc = _doc()
    for name in ("speed_kmh", "temp_c", "current_a"):
        del doc["signals"][name]["min"], doc["signals"][name]["max"]
    del doc["signals"]["soc_pct"]["max"]  # one end from the config, the other from the DBC
    config = parse_can_config(doc, FOREIGN_CONFIG)
    assert config.signals["speed_kmh"].min is None and config.signals["soc_pct"].min == 0
    signals = check_against_dbc(config.signals, load_dbc(config.dbc_path))
    ranges = {n: (s.min, s.max) for n, s in signals.items() if s.range_from_dbc}
    assert ranges == {
        "speed_kmh": (0.0, pytest.approx(252.0)),  # m/s [0|70] x 3.6
        "current_a": (-1600.0, 1600.0),  # x -1: the ends swap
        "soc_pct": (0.0, 100.0),
        "temp_c": (pytest.approx(-73.15), pytest.approx(126.85)),  # K [200|400] - 273.15
    }
    assert not signals["voltage_v"].range_from_dbc and signals["voltage_v"].max == 1000


def test_a_negative_scale_swaps_the_dbc_range():
    db = cantools.database.load_string(
        'VERSION ""\nBS_:\nBU_: A\nBO_ 1 M: 8 A\n'
        ' SG_ S : 0|16@1+ (0.1,0) [0|100] "" A\n SG_ N : 16|16@1+ (0.1,0) [0|0] "" A\n',
        database_format="dbc",
    )
    spec = SignalSpec("current_a", "M", "S", None, None, scale=-2.0, offset=10.0)
    (got,) = check_against_dbc({"current_a": spec}, db).values()
    assert (got.min, got.max, got.range_from_dbc) == (-190.0, 10.0, True)
    seen = []
    decoder = Decoder(db, {"current_a": spec}, lambda i, t, v: seen.append(v))
    decoder.feed(
        1.0, can.Message(arbitration_id=1, is_extended_id=False, data=bytes([232, 3]) + bytes(6))
    )
    assert seen == [pytest.approx(100.0 * -2.0 + 10.0)]  # raw 1000 x 0.1 = 100: the DBC's max
    none = SignalSpec("current_a", "M", "N", None, None)  # [0|0]: the DBC gives no range
    with pytest.raises(
        SignalMapError,
        match=r"^my.yaml: signals.current_a.min: missing, and x.dbc gives M.N no range",
    ):
        check_against_dbc({"current_a": none}, db, "my.yaml", "x.dbc")
