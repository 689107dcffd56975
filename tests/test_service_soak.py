"""A long drive through the whole service, unpaced (24 simulated hours with every driver,
15-45 degC and charging stops, and the memory it takes: bench/bench_soak.py): the bundled
trip twice over, 50 minutes, into a real Zenoh publisher. No crash, no drift of the tick
schedule (tick k is stamped first + k - 1 s of log time, to the millisecond), every tick
published, and the estimator's resets (at the seam, where the SOC and temperature jump
back to the trip's start) counted alike in health and in the estimates."""

from __future__ import annotations

from dataclasses import replace

from service_helpers import free_port, repeated_log
from test_service_runner import make_config

from packtherm.drivers.zenoh_publisher import ZenohPublisher
from packtherm.drivers.zenoh_session import ZenohSettings
from packtherm.service.onboard.runner import Runner


class Counting:
    """Passes payloads on to the publisher, keeping the checks' figures, not the payloads."""

    def __init__(self, inner: ZenohPublisher) -> None:
        self.inner = inner
        self.count: dict[str, int] = {}
        self.drift: list[tuple[int, float]] = []
        self.first: float | None = None
        self.resets = -1
        self.health: dict = {}

    def put(self, kind: str, payload: dict) -> bool:
        self.count[kind] = self.count.get(kind, 0) + 1
        if kind == "estimate":
            tick, stamp = payload["tick"], payload["timestamp_unix_s"]
            if self.first is None:
                self.first = stamp - (tick - 1)
            if abs(stamp - (self.first + tick - 1)) > 1e-3:
                self.drift.append((tick, stamp))
            self.resets = payload["resets"]
        elif kind == "health":
            self.health = payload
        return self.inner.put(kind, payload)


def test_a_long_drive_unpaced(tmp_path):
    span = repeated_log(tmp_path / "long.log", 2)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = replace(make_config(tmp_path, **{"health.every_s": 1}),
                     zenoh=ZenohSettings(listen=(endpoint,)))  # fmt: skip
    with ZenohPublisher(config.zenoh, config.vehicle_id) as publisher:
        sink = Counting(publisher)
        runner = Runner(config, sink, log_path=tmp_path / "long.log", speed=0, save_state=False)
        runner.run()
    ticks = runner.stats.ticks
    assert ticks == int(span) and runner.stats.gap_ticks == 0
    assert sink.drift == []
    assert sink.count["estimate"] == ticks and sink.count["forecast"] >= ticks - 1
    assert publisher.sent["forecast"] == sink.count["forecast"]  # zenoh took every one
    assert publisher.failed == dict.fromkeys(publisher.kinds, 0)
    health = runner.health()
    assert health["estimator"]["resets"] == sink.resets >= 1  # at the seam
    assert health["clock_steps"]["steps"] == 0 and health["tick_overruns"] == 0
