"""Zenoh going wrong around `packtherm run` (as processes): a live service whose port is busy
at start estimates on and publishes once it is free; a depot router killed and started
again while a replay publishes: the service goes on, publishes again, and a depot
subscriber's miss detection accounts for every forecast it did not get."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from service_helpers import cut_log, free_port, read_subscriber, start_subscriber

pytestmark = pytest.mark.slow

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]
QUICK = "{connect: {retry: {period_init_ms: 100, period_max_ms: 500, period_increase_factor: 1.5}}}"
DEPOT_SUBSCRIBER = r"""
import json, sys, threading, time, zenoh
from zenoh.ext import HistoryConfig, RecoveryConfig, declare_advanced_subscriber
endpoint, seconds = sys.argv[1], float(sys.argv[2])
lock = threading.Lock()
def emit(record):
    with lock:
        sys.stdout.write(json.dumps(record) + "\n")
        sys.stdout.flush()
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')  # at the depot, behind the router only
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("connect/retry", '{"period_init_ms": 100, "period_max_ms": 500}')
for attempt in range(100):  # a client fails at once while the router is not up yet
    try:
        session = zenoh.open(conf)
        break
    except zenoh.ZError:
        time.sleep(0.2)
with session:
    sub = declare_advanced_subscriber(session, "vehicle/bus-001/bms/thermal/forecast",
        lambda s: emit({"tick": json.loads(s.payload.to_bytes())["tick"]}),
        history=HistoryConfig(detect_late_publishers=True, max_samples=60),
        recovery=RecoveryConfig(heartbeat=True), subscriber_detection=True)
    sub.sample_miss_listener(lambda m: emit({"missed": m.nb}))
    emit({"ready": 1})
    time.sleep(seconds)
"""


def lines_until(stream, needle: str, timeout_s: float) -> list[str]:
    """Lines of `stream` up to the first holding `needle` (a thread reads, so it is bounded)."""
    got: list[str] = []
    found = threading.Event()

    def read() -> None:
        for line in stream:
            got.append(line)
            if needle in line:
                found.set()
                return

    threading.Thread(target=read, daemon=True).start()
    assert found.wait(timeout_s), f"no {needle!r} in {timeout_s} s: {got}"
    return got


def test_a_live_service_whose_port_is_busy_estimates_on_and_publishes_once_free(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    endpoint = f"tcp/127.0.0.1:{busy.getsockname()[1]}"
    env = {**os.environ, "PACKTHERM_CAN_INTERFACE": "virtual", "PACKTHERM_CAN_CHANNEL": "silent",
           "PACKTHERM_HEALTH_EVERY_S": "1"}  # fmt: skip
    run = subprocess.Popen([*PACKTHERM, "run", "--no-state", "--listen", endpoint],
                           stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        said = lines_until(run.stderr, "estimating without publishing", 60.0)
        assert f"cannot listen on {endpoint}: the address is in use" in said[-1]
        time.sleep(2.0)  # the service ticks on, unpublished
        busy.close()
        sub = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/**", 7.0)
        _, samples = read_subscriber(sub)
    finally:
        busy.close()
        run.send_signal(signal.SIGTERM)
        _, err = run.communicate(timeout=20)
    assert run.returncode == 0, err
    assert "session open after" in err
    health = [json.loads(s["payload"]) for s in samples if s["key"].endswith("/health")]
    assert health, samples[:3]
    zenoh = health[-1]["zenoh"]
    assert zenoh["session_open"] and zenoh["open_failures"] >= 1
    assert zenoh["unpublished"]["estimate"] >= 2  # ticks that ran while it could not publish
    assert health[-1]["ticks"] > zenoh["unpublished"]["estimate"]


def test_a_router_that_goes_away_and_comes_back(tmp_path):
    log = cut_log(tmp_path / "l.log", 0.0, 200.0)
    quick = tmp_path / "quick.json5"
    quick.write_text(QUICK)
    port = free_port()
    router_ep = f"tcp/127.0.0.1:{port}"

    def router() -> subprocess.Popen:
        return subprocess.Popen([*PACKTHERM, "router", "--listen", router_ep, "--seconds", "60"],
                                stderr=subprocess.DEVNULL)  # fmt: skip

    depot = router()
    sub = subprocess.Popen([sys.executable, "-c", DEPOT_SUBSCRIBER, router_ep, "60"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen = lines_until(sub.stdout, "ready", 30.0)
    run = subprocess.Popen(
        [*PACKTHERM, "run", "--log", str(log), "--speed", "20", "--no-state", "--zenoh-config",
         str(quick), "--connect", router_ep, "--listen", f"tcp/127.0.0.1:{free_port()}"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        seen += lines_until(sub.stdout, '"tick"', 30.0)
        time.sleep(1.0)
        depot.kill()  # the depot's router goes away for 5 s: 100 ticks at 20x, the
        depot.wait()  # publishers cache 60
        time.sleep(5.0)
        depot = router()
        _, err = run.communicate(timeout=60)
        time.sleep(1.5)  # what is still on its way
        sub.terminate()
        out, _ = sub.communicate(timeout=20)
    finally:
        for p in (run, sub, depot):
            p.kill()
            p.wait()
    assert run.returncode == 0, err
    published = int(re.search(r"(\d+) forecasts published", err).group(1))
    lines = seen + out.splitlines()
    records = [json.loads(line) for line in lines if line.startswith("{")]
    ticks = [r["tick"] for r in records if "tick" in r]
    missed = sum(r["missed"] for r in records if "missed" in r)
    assert missed > 0, "the outage went unnoticed"
    assert len(ticks) == len(set(ticks)) and min(ticks) <= 2  # (the first put can race the
    # subscriber's interest to a publisher that has just connected; miss detection counts
    # from the first sample a subscriber gets)
    assert len(ticks) + missed == published - min(ticks) + 1  # each received or counted missed
    assert max(ticks) == published  # published again after the router came back
