"""Load (ten minutes of it, and the CPU share and tick latency: bench/bench_bus_load.py and
bench/bench_subscribers.py): a live service on a saturated bus, ~4,000 frames/s of which
the drive's mapped frames are one in a hundred, loses none of them; ten subscribers and a
late joiner on loopback each get every forecast."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from bus_load import fan_out, saturate
from service_helpers import BUNDLED_LOG, cut_log, free_port
from test_service_runner import ListSink, make_config

from packtherm.drivers.zenoh_session import ZenohSettings

pytestmark = pytest.mark.slow
SECONDS = 5.0
FPS = 4000.0


def test_a_saturated_bus_loses_no_mapped_frame(tmp_path):
    channel = f"saturated-{time.monotonic_ns()}"
    config = make_config(tmp_path, **{"can.interface": "virtual", "can.channel": channel})
    sink = ListSink()
    run = saturate(config, sink, BUNDLED_LOG, FPS, SECONDS)
    sender, c = run.sender, run.counters
    assert sender.unrelated_sent >= 0.9 * FPS * SECONDS - sender.mapped_sent  # it was busy
    assert c["frames_seen"] == sender.mapped_sent > 0  # every mapped frame, and only those
    assert c["frames_used"] == sender.mapped_sent  # all decoded and used
    ticks = [p["tick"] for p in sink.of("estimate")]
    assert ticks == list(range(1, len(ticks) + 1)) and len(ticks) >= SECONDS


def test_ten_subscribers_and_a_late_joiner_each_get_every_forecast(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = replace(make_config(tmp_path), zenoh=ZenohSettings(listen=(endpoint,)))
    log = cut_log(tmp_path / "l.log", 0.0, 70.0)  # 3.5 s at 20x
    run = fan_out(config, log, speed=20)
    assert len(run.got) == 11 and len(run.published) >= 65
    for k, ticks in enumerate(run.got):
        missing = sorted(set(run.published) - set(ticks))
        assert sorted(set(ticks)) == run.published, (k, missing[:10])
        assert len(ticks) == len(run.published), k  # none twice
    assert run.missed == 0
