"""The live loop through a flapping CAN interface and a wall clock stepped by an hour each
way: a tick every second throughout, a reconnection after every flap and counters that
show each, and timestamps that step only where the payloads flag the step."""

from __future__ import annotations

import errno
import itertools
import os
import threading
import time

import can
import pytest
from service_helpers import check_payload, cut_log
from test_service_runner import ListSink, make_config

from packtherm.service.onboard.runner import Runner

# the interface goes down for a second every 2.5 s, for 10 s here and for a minute in the
# long form (`make flaps`: FLAP_FOR_S=60)
FLAP_FOR_S = float(os.environ.get("FLAP_FOR_S", "10"))
FLAPS = tuple((2.5 * k, 2.5 * k + 1.0) for k in range(1, int(FLAP_FOR_S / 2.5) + 1))
STEPS = ((4.2, 3600.0), (9.1, -3600.0))  # s after the start: the wall clock steps by
RUN_S = FLAPS[-1][1] + 5.0  # the slow messages (SOC, ambient) have come again


class SteppedClock:
    """The wall clock the bus stamps frames with, stepped as an NTP step would."""

    def __init__(self) -> None:
        self.offset = 0.0

    def __call__(self) -> float:
        return time.time() + self.offset


class FlappingBus:
    """A virtual bus whose interface is down during each of `FLAPS` (ENETDOWN, as SocketCAN
    reports), measured from `t0`."""

    def __init__(self, channel: str, t0: float) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
        self.t0 = t0

    def recv(self, timeout=None):
        now = time.monotonic() - self.t0
        if any(a <= now < b for a, b in FLAPS):
            time.sleep(0.05)
            raise can.CanOperationError("interface down", error_code=errno.ENETDOWN)
        return self.bus.recv(timeout)

    def shutdown(self):
        self.bus.shutdown()


@pytest.mark.slow
def test_flaps_and_clock_steps_keep_the_cadence_and_are_counted(tmp_path):
    channel = f"flapping-{time.monotonic_ns()}"
    config = make_config(tmp_path, **{"can.interface": "virtual", "can.channel": channel,
                                      "health.every_s": 1})  # fmt: skip
    clock, sink = SteppedClock(), ListSink()
    t0 = time.monotonic()
    runner = Runner(config, sink, bus_factory=lambda **kw: FlappingBus(channel, t0),
                    save_state=False, wall_clock=clock)  # fmt: skip
    thread = threading.Thread(target=runner.run)
    thread.start()
    frames = list(can.LogReader(str(cut_log(tmp_path / "live.log", 0.0, RUN_S + 10.0))))
    steps = list(STEPS)
    sent = 0
    with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx:
        f0 = frames[0].timestamp
        for m in frames:  # the log replayed live, stamped with the (stepped) wall clock
            while steps and time.monotonic() - t0 >= steps[0][0]:
                clock.offset += steps.pop(0)[1]
            if time.monotonic() - t0 >= RUN_S:
                break
            wait = (m.timestamp - f0) - (time.monotonic() - t0)
            if wait > 0:
                time.sleep(wait)
            m.timestamp = clock()
            tx.send(m)
            sent += 1
        ticks_while_sending = len(sink.of("estimate"))
    runner.stop()
    thread.join(timeout=5)
    elapsed = time.monotonic() - t0
    assert not thread.is_alive()

    estimates = sink.of("estimate")
    ticks = [p["tick"] for p in estimates]
    assert ticks == list(range(1, len(ticks) + 1))  # every tick published, none twice
    assert elapsed - 2 <= len(ticks) <= elapsed + 1  # one a second, also while down
    health = sink.of("health")[-1]
    check_payload("health", health)
    can_health = health["can"]
    assert can_health["bus_episodes"] == len(FLAPS) == can_health["bus_reconnects"]
    assert can_health["bus_connected"]
    # all valid again after the last flap, while the bus still carried the log (the ticks
    # after it stopped, up to the runner's stop, may find the slow messages stale)
    sending = [h for h in sink.of("health") if h["tick"] < ticks_while_sending]
    assert sending[-1]["tick"] >= FLAPS[-1][1] + 3 and sending[-1]["stale_inputs"] == []
    assert can_health["frames_seen"] == can_health["frames_used"] + sum(
        can_health["rejected"].values()
    )
    assert 0 < can_health["frames_seen"] <= sent
    # a stamp away from the previous one plus a second carries the step, and only such
    flagged = []
    for before, after in itertools.pairwise(estimates):
        step = after["timestamp_unix_s"] - before["timestamp_unix_s"] - 1.0
        if "clock_step_s" in after:
            flagged.append(after["clock_step_s"])
            assert after["clock_step_s"] == pytest.approx(step, abs=0.01)
        else:
            assert abs(step) <= 2.0, (before, after)
    assert [round(s / 60) for s in flagged] == [60, -60]
    assert health["clock_steps"] == {"steps": 2, "last_step_s": flagged[-1]}
    assert can_health["rejected"]["timestamp_backwards"] == 0  # frames follow the steady timeline
    assert can_health["timeline_resets"] == 0
    print(f"\n{elapsed:.0f} s live, {len(FLAPS)} flaps: {can_health['bus_episodes']} episodes, "
          f"{can_health['bus_reconnects']} reconnections; {len(ticks)} ticks, each published "
          f"once; {can_health['frames_seen']:,} frames seen of {sent:,} sent; clock steps "
          f"flagged {[round(s) for s in flagged]} s")  # fmt: skip
