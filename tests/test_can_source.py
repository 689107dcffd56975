"""CAN sources: log formats, garbage lines, pacing, reconnect with backoff, virtual-bus round trip."""

from __future__ import annotations

import errno
import itertools
import logging
import math
import threading
import uuid

import can
import pytest
from can_synth import DEFAULT_CONFIG, encode_drive, load, synthetic_drive, write_log
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from packtherm.drivers import bus_source, log_source
from packtherm.drivers.bus_source import Backoff, BusSource
from packtherm.drivers.can_decode import Decoder
from packtherm.drivers.can_source import SourceError
from packtherm.drivers.log_source import LogSource
from packtherm.service.commands.replay import replay
from packtherm.service.onboard.sampler import Sampler, ingest


@pytest.fixture(scope="module")
def drive_frames():
    config, db = load(DEFAULT_CONFIG)
    return encode_drive(config, db, synthetic_drive(n_s=5))


def key(msg):
    return (msg.arbitration_id, msg.is_extended_id, bytes(msg.data))


@pytest.mark.parametrize("suffix", [".log", ".log.gz", ".asc", ".blf", ".csv", ".trc"])
def test_log_source_reads_every_format_python_can_writes(tmp_path, drive_frames, suffix):
    path = write_log(drive_frames, tmp_path / f"drive{suffix}")
    with LogSource(path) as source:
        got = list(source)
    assert [key(m) for _, m in got] == [key(m) for m in drive_frames]
    t0, t0_ref = got[0][0], drive_frames[0].timestamp  # ASC stores time since start
    for (ts, msg), ref in zip(got, drive_frames, strict=True):
        assert ts == msg.timestamp
        assert ts - t0 == pytest.approx(ref.timestamp - t0_ref, abs=2e-5)
    assert source.unreadable == 0 and source.frames_read == len(drive_frames)


def test_log_source_errors_name_the_file(tmp_path):
    with pytest.raises(SourceError, match="no such file"):
        LogSource(tmp_path / "missing.log")
    (tmp_path / "x.weird").write_text("")
    with pytest.raises(SourceError, match=r"x\.weird"):
        LogSource(tmp_path / "x.weird")
    with pytest.raises(SourceError, match="speed"):
        LogSource(write_log([], tmp_path / "e.log"), speed=0)


NOT_NEWLINE = st.characters(blacklist_characters="\n\r", blacklist_categories=("Cs",))
garbage = st.one_of(
    st.text(NOT_NEWLINE, max_size=40),
    st.binary(max_size=40).map(lambda b: b.replace(b"\n", b"").replace(b"\r", b"")),
    st.sampled_from(["(nan) vcan0 123#00", "(1.0) vcan0 123#", "(x) y z#", "(1.0) vcan0 #", "##"]),
)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(junk=st.lists(st.tuples(st.integers(0, 200), garbage), max_size=25))
def test_garbage_lines_never_raise_and_everything_is_accounted_for(tmp_path, drive_frames, junk):
    good = write_log(drive_frames, tmp_path / "good.log").read_bytes().splitlines()
    lines = list(good)
    for pos, line in sorted(junk, key=lambda j: -j[0]):
        lines.insert(min(pos, len(lines)), line.encode() if isinstance(line, str) else line)
    path = tmp_path / "junk.log"
    path.write_bytes(b"\n".join(lines) + b"\n")
    config, db = load(DEFAULT_CONFIG)
    sampler = Sampler(config.signals, config.stale_after_s)
    decoder = Decoder(db, config.signals, sampler.add)
    with LogSource(path) as source:
        frames = list(source)
        ingest(frames, decoder, sampler)
    nonblank = sum(1 for line in lines if line.decode("utf-8", "replace").strip())
    assert source.frames_read + source.unreadable == nonblank
    got = iter(key(m) for _, m in frames)
    assert all(k in got for k in (key(m) for m in drive_frames))  # the real frames, in order
    c = decoder.counters()
    assert c["frames_seen"] == len(frames) == c["frames_used"] + sum(c["rejected"].values())


class FakeClock:
    """perf_counter + Event.wait that advance virtual time, recording each wait."""

    def __init__(self):
        self.now = 0.0
        self.waits = []

    def perf_counter(self):
        return self.now

    def wait(self, d):
        self.waits.append(d)
        self.now += d
        return False

    def is_set(self):
        return False


def test_paced_log_follows_timestamps_times_speed_and_shortens_long_gaps(tmp_path, monkeypatch):
    times = [100.0, 101.0, 103.0, 203.0]  # the last gap (100 s) is over max_gap_s
    frames = [can.Message(timestamp=t, arbitration_id=1, data=b"\x01") for t in times]
    path = write_log(frames, tmp_path / "p.log")
    lines = path.read_text().splitlines()
    lines.insert(0, "(nan) vcan0 001#01")  # a garbage time neither paces nor breaks pacing
    lines.insert(3, "(inf) vcan0 001#01")
    path.write_text("\n".join(lines) + "\n")
    times = [math.nan, 100.0, 101.0, math.inf, 103.0, 203.0]
    clock = FakeClock()
    monkeypatch.setattr(log_source.time, "perf_counter", clock.perf_counter)
    source = LogSource(path, speed=4.0, max_gap_s=60.0)
    source._closed = clock
    got = [ts for ts, _ in source]
    assert got[1:] == times[1:] and math.isnan(got[0])
    assert clock.waits == pytest.approx([0.25, 0.5, 15.0])  # 1/4, 2/4, 60/4 s


class ScriptedBus:
    """Stands in for a python-can bus: yields frames, raises where the script says."""

    def __init__(self, script):
        self.script = list(script)
        self.shut = False

    def recv(self, timeout=None):
        if not self.script:
            return None
        item = self.script.pop(0)
        if isinstance(item, Exception):
            raise item
        return item

    def shutdown(self):
        self.shut = True


def data(i):
    return can.Message(timestamp=10.0 + i, arbitration_id=0x100, data=bytes([i]))


def test_bus_going_away_is_retried_with_capped_backoff_and_reading_resumes(caplog):
    netdown = can.CanOperationError("Network is down", errno.ENETDOWN)  # ip link set down
    gone = can.CanOperationError("No such device", errno.ENODEV)  # adapter unplugged
    busoff = can.Message(timestamp=0, is_error_frame=True, arbitration_id=bus_source.CAN_ERR_BUSOFF)
    bus_a = ScriptedBus([data(0), netdown, data(1), gone])
    bus_b = ScriptedBus([data(2), busoff, busoff, data(3), netdown, netdown])
    bus_c = ScriptedBus([None, data(4), data(5)])
    buses = [
        bus_a,  # down and up again (same socket kept), then unplugged
        OSError(errno.ENODEV, "No such device"),
        OSError(errno.ENODEV, "No such device"),
        can.CanInitializationError("still gone"),
        OSError(errno.ENODEV, "No such device"),
        bus_b,  # back; bus-off once; down, and it keeps failing: reopen
        bus_c,
    ]
    opened = []

    def factory(**kwargs):
        opened.append(kwargs)
        item = buses.pop(0)
        if isinstance(item, Exception):
            raise item
        return item

    waits = []
    caplog.set_level(logging.WARNING, logger="packtherm.can")
    source = BusSource(
        "virtual", "x", can_filters=[{"can_id": 0x100, "can_mask": 0x7FF}],
        backoff=Backoff(initial_s=0.2, factor=2.0, max_s=1.0), bus_factory=factory,
        wait=waits.append, bitrate=500000,
    )  # fmt: skip
    got = [m for _, m in itertools.islice(source, 8)]
    assert [m.data[0] for m in got if not m.is_error_frame] == [0, 1, 2, 3, 4, 5]
    assert waits == [0.2, 0.4, 0.8, 1.0, 1.0, 0.2]  # doubling, capped; reset once frames flow
    assert len(opened) == 7  # not reopened after a single ENETDOWN: data(1) came on bus_a
    assert source.episodes == 4 and source.reconnects == 3  # 3 outages + 1 bus-off
    assert opened[0] == {
        "interface": "virtual",
        "channel": "x",
        "bitrate": 500000,
        "can_filters": [{"can_id": 0x100, "can_mask": 0x7FF}],
    }
    messages = [r.getMessage() for r in caplog.records]
    assert sum("unavailable" in m for m in messages) == 3  # once per episode, not per retry
    assert sum("same socket" in m for m in messages) == 2
    assert sum("back after" in m for m in messages) == 3
    assert sum("bus-off" in m and "again" not in m for m in messages) == 1
    assert sum("again after bus-off" in m for m in messages) == 1


def test_configuration_mistakes_raise_at_once():
    with pytest.raises(SourceError, match="socketkan"):
        BusSource("socketkan", "vcan0")

    def no_af_can(**kw):
        raise OSError(errno.EAFNOSUPPORT, "Address family not supported by protocol")

    with pytest.raises(SourceError, match="no CAN support"):
        BusSource("socketcan", "vcan0", bus_factory=no_af_can)


def test_close_from_another_thread_ends_the_iteration():
    source = BusSource("virtual", f"quiet-{uuid.uuid4()}", poll_s=0.05)
    threading.Timer(0.2, source.close).start()
    assert list(source) == []


@pytest.mark.parametrize("filtered", [True, False], ids=["can_filters", "no_filters"])
def test_virtual_bus_round_trip_equals_reading_the_log(tmp_path, drive_frames, filtered):
    noise = [
        can.Message(timestamp=m.timestamp, arbitration_id=0x7E0 + i % 8, data=bytes(8))
        for i, m in enumerate(drive_frames)
    ]
    busy = sorted(drive_frames + noise, key=lambda m: m.timestamp)
    path = write_log(busy, tmp_path / "busy.log")
    config, db = load(DEFAULT_CONFIG)

    def pipeline():
        sampler = Sampler(config.signals, config.stale_after_s)
        return sampler, Decoder(db, config.signals, sampler.add)

    sampler, decoder = pipeline()
    with LogSource(path) as source:
        from_file = ingest(source, decoder, sampler)

    sampler, bus_decoder = pipeline()
    channel = f"rt-{uuid.uuid4()}"
    filters = bus_decoder.can_filters() if filtered else None
    with BusSource("virtual", channel, can_filters=filters, poll_s=0.05) as source:
        watchdog = threading.Timer(30.0, source.close)
        watchdog.start()
        sender = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)

        def send():
            with sender, LogSource(path) as log:
                replay(log, sender)

        threading.Thread(target=send).start()
        expected = len(drive_frames) if filtered else len(busy)
        from_bus = ingest(itertools.islice(source, expected), bus_decoder, sampler)
        watchdog.cancel()
    assert [s.time_s for s in from_bus] == [s.time_s for s in from_file]
    for a, b in zip(from_bus, from_file, strict=True):
        assert a.value.tobytes() == b.value.tobytes() and (a.valid == b.valid).all()
    c = bus_decoder.counters()
    assert c["frames_used"] == len(drive_frames)
    assert c["rejected"]["unknown_id"] == (0 if filtered else len(noise))


def test_idle_stop_ends_the_iteration_after_the_traffic_stops():
    channel = f"idle-{uuid.uuid4()}"
    source = BusSource("virtual", channel, poll_s=0.02, idle_stop_s=0.1)
    watchdog = threading.Timer(30.0, source.close)
    watchdog.start()
    with can.Bus(interface="virtual", channel=channel) as tx:
        for i in range(5):
            tx.send(data(i))
        got = [m.data[0] for _, m in source]
    watchdog.cancel()
    assert got == [0, 1, 2, 3, 4] and not source.closed


def test_closing_a_paced_log_from_another_thread_ends_it(tmp_path):
    frames = [can.Message(timestamp=float(t), arbitration_id=1, data=b"\x01") for t in range(5)]
    source = LogSource(write_log(frames, tmp_path / "slow.log"), speed=0.001)  # 1000 s apart
    threading.Timer(0.2, source.close).start()
    assert [ts for ts, _ in source] == [0.0]
