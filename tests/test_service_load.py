"""Load (ten minutes of it, and the CPU share and tick latency: bench/bench_bus_load.py and
bench/bench_subscribers.py): a live service on a saturated bus, ~4,000 frames/s of which
the drive's mapped frames are one in a hundred, loses none of them; ten subscribers and a
late joiner on loopback each get every forecast."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import can
import pytest
from bus_load import SaturatedSender
from service_helpers import BUNDLED_LOG, cut_log, free_port
from test_service_runner import ListSink, make_config

from packtherm.drivers.zenoh_publisher import ZenohPublisher
from packtherm.drivers.zenoh_session import QUICK_RECONNECT, ZenohSettings
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber
from packtherm.service.onboard.runner import Runner

pytestmark = pytest.mark.slow
SECONDS = 5.0
FPS = 4000.0


def test_a_saturated_bus_loses_no_mapped_frame(tmp_path):
    channel = f"saturated-{time.monotonic_ns()}"
    config = make_config(tmp_path, **{"can.interface": "virtual", "can.channel": channel})
    sink = ListSink()
    runner = Runner(config, sink, save_state=False)
    mapped = {f["can_id"] for f in runner.decoder.can_filters()}
    sender = SaturatedSender(channel, list(can.LogReader(str(BUNDLED_LOG))), mapped, FPS, SECONDS)
    thread = threading.Thread(target=runner.run)
    thread.start()
    time.sleep(0.5)  # the bus is open
    sender.start()
    sender.join(timeout=SECONDS + 30)
    time.sleep(1.5)  # the last frames are read and ticked
    runner.stop()
    thread.join(timeout=10)
    c = runner.decoder.counters()
    assert sender.unrelated_sent >= 0.9 * FPS * SECONDS - sender.mapped_sent  # it was busy
    assert c["frames_seen"] == sender.mapped_sent > 0  # every mapped frame, and only those
    assert c["frames_used"] == sender.mapped_sent  # all decoded and used
    ticks = [p["tick"] for p in sink.of("estimate")]
    assert ticks == list(range(1, len(ticks) + 1)) and len(ticks) >= SECONDS


def test_ten_subscribers_and_a_late_joiner_each_get_every_forecast(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = replace(make_config(tmp_path), zenoh=ZenohSettings(listen=(endpoint,)))
    log = cut_log(tmp_path / "l.log", 0.0, 70.0)  # 3.5 s at 20x
    settings = ZenohSettings(connect=(endpoint,), default_listen=("tcp/127.0.0.1:0",),
                             extra=QUICK_RECONNECT)  # fmt: skip
    with ZenohPublisher(config.zenoh, config.vehicle_id) as publisher:
        subscribers = [ZenohSubscriber(settings, kinds="forecast").open() for _ in range(10)]
        try:
            time.sleep(1.0)  # each is connected and has declared its interest
            late: list[ZenohSubscriber] = []
            published: list[int] = []

            def on_tick(result) -> None:
                if result.forecasts:
                    published.append(result.tick)
                if result.tick == 30:
                    late.append(ZenohSubscriber(settings, kinds="forecast").open())

            Runner(config, publisher, log_path=log, speed=20, save_state=False,
                   on_tick=on_tick).run()  # fmt: skip
            time.sleep(1.5)  # what is on its way
            everyone = [*subscribers, *late]
            got = []
            for sub in everyone:
                ticks = []
                while not sub.queue.empty():
                    ticks.append(sub.queue.get().payload["tick"])
                got.append(ticks)
        finally:
            for sub in [*subscribers, *late]:
                sub.close()
    assert len(late) == 1 and len(published) >= 65
    for k, ticks in enumerate(got):
        assert sorted(set(ticks)) == published, (k, sorted(set(published) - set(ticks))[:10])
        assert len(ticks) == len(published), k  # none twice
    assert sum(sub.missed for sub in everyone) == 0
