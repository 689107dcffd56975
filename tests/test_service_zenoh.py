"""`packtherm run` as a process, seen over Zenoh from other processes: a plain eclipse-zenoh
subscriber, a late joiner served from the publisher's cache, the third-party zenoh-cli,
a fleet behind one router, a subscriber that restarts; config errors, SIGTERM (kill -9
under a supervisor: test_service_kill.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from service_helpers import (
    Lines,
    check_payload,
    cut_log,
    free_port,
    read_subscriber,
    start_subscriber,
)

pytestmark = pytest.mark.slow

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]


def service(log: Path, endpoint: str, *extra: str, vehicle: str = "bus-001", env=None, speed="5"):
    return subprocess.Popen(
        [*PACKTHERM, "run", "--log", str(log), "--speed", speed, "--vehicle-id", vehicle,
         "--listen", endpoint, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, **(env or {})},
    )  # fmt: skip


@pytest.fixture(scope="module")
def log_120s(tmp_path_factory) -> Path:
    return cut_log(tmp_path_factory.mktemp("zlogs") / "l.log", 0.0, 120.0)


def payloads(samples: list[dict], kind: str) -> list[dict]:
    return [json.loads(s["payload"]) for s in samples if s["key"].endswith("/" + kind)]


def test_a_separate_subscriber_gets_forecasts_at_1_hz_of_log_time(tmp_path, log_120s):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = service(log_120s, endpoint, "--no-state", speed="10")
    sub = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/**", 14.0)
    _ready, samples = read_subscriber(sub)
    _out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    forecasts = payloads(samples, "forecast")
    assert len(forecasts) >= 40
    assert all(s["encoding"] == "application/json" for s in samples)
    for f in forecasts[::10]:
        check_payload("forecast", f)
    stamps = np.array([f["timestamp_unix_s"] for f in forecasts])
    assert np.allclose(np.diff(stamps), 1.0)  # 1 Hz of the log's time, none lost
    ticks = [f["tick"] for f in forecasts]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))
    for kind in ("estimate", "precool", "health"):
        check_payload(kind, payloads(samples, kind)[-1])


def test_a_late_joiner_gets_the_latest_forecast_from_the_cache_at_once(tmp_path, log_120s):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    # 0.2 x: a tick every 5 s, so a forecast within 1.5 s of joining came from the cache
    run = service(log_120s, endpoint, "--no-state", speed="0.2")
    try:
        time.sleep(14.0)  # the service started and published a few ticks
        late = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/forecast", 2.5)
        ready, samples = read_subscriber(late)
    finally:
        run.send_signal(signal.SIGTERM)
        run.communicate(timeout=20)
    assert samples, "the late joiner got nothing"
    first = samples[0]
    assert first["t"] - ready < 1.5
    check_payload("forecast", json.loads(first["payload"]))


def test_the_third_party_zenoh_cli_receives_valid_json(tmp_path, log_120s):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cli = Path(sys.executable).with_name("zenoh")
    assert cli.is_file(), "zenoh-cli (dev extra) is not installed"
    run = service(log_120s, endpoint, "--no-state", speed="5")
    sub = subprocess.Popen(
        [str(cli), "--mode", "peer", "--connect", endpoint, "subscribe",
         "-k", "vehicle/bus-001/bms/thermal/forecast", "--decoder", "text"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        time.sleep(10.0)
    finally:
        sub.terminate()
        out, _ = sub.communicate(timeout=10)
        run.send_signal(signal.SIGTERM)
        run.communicate(timeout=20)
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) >= 10
    for line in lines[-5:]:
        check_payload("forecast", json.loads(line))


def test_a_fleet_behind_one_router(tmp_path, log_120s):
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([*PACKTHERM, "router", "--listen", router_ep, "--seconds", "40"],
                              stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(2.0)
    buses = [
        service(
            log_120s,
            f"tcp/127.0.0.1:{free_port()}",
            "--no-state",
            "--connect",
            router_ep,
            vehicle=v,
            speed="10",
        )
        for v in ("bus-A", "bus-B")
    ]
    sub = start_subscriber(router_ep, "vehicle/*/bms/thermal/forecast", 12.0)
    _, samples = read_subscriber(sub)
    for b in buses:
        b.communicate(timeout=60)
    router.send_signal(signal.SIGTERM)
    router.communicate(timeout=20)
    assert router.returncode == 0
    seen = {json.loads(s["payload"])["vehicle_id"] for s in samples}
    assert seen == {"bus-A", "bus-B"}


def test_the_service_keeps_publishing_while_its_subscriber_restarts(tmp_path, log_120s):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = service(log_120s, endpoint, "--no-state", speed="5")  # a 24 s replay
    # 8 s: the service may take several seconds to start on a loaded machine
    first = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/forecast", 8.0)
    _, a = read_subscriber(first)
    time.sleep(2.0)  # nobody listening: the service goes on
    second = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/forecast", 5.0)
    _, b = read_subscriber(second)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=20)
    ta = [json.loads(s["payload"])["tick"] for s in a]
    tb = [json.loads(s["payload"])["tick"] for s in b]
    assert ta and tb and min(tb) > max(ta) + 5  # ticks went on while no one was there
    assert run.returncode == 0, err


def test_a_config_error_is_one_line_and_exit_78(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle_id: bus-001\nprecool: {limit_c: hot}\n")
    proc = subprocess.run([*PACKTHERM, "run", "--config", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 78
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("packtherm run: config error: ") and str(bad) in proc.stderr
    env = {**os.environ, "PACKTHERM_PRECOOL_LIMIT_C": "warm"}
    proc = subprocess.run([*PACKTHERM, "run"], capture_output=True, text=True, env=env)
    assert proc.returncode == 78 and "PACKTHERM_PRECOOL_LIMIT_C" in proc.stderr


def test_sigterm_finishes_the_tick_saves_and_exits_0_within_2_s(tmp_path, log_120s):
    env = {"PACKTHERM_STATE_DIR": str(tmp_path / "state"), "PACKTHERM_STATE_SAVE_EVERY_S": "1000"}
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = service(log_120s, endpoint, env=env, speed="2")
    sub = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/forecast", 60.0)
    heard, k = Lines(sub.stdout), -1
    for _ in range(5):  # five forecasts published, however slow the start
        k = heard.wait_for('"payload"', 60.0, after=k + 1)
    sub.kill()
    sub.wait(timeout=10)
    t0 = time.monotonic()
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=10)
    assert run.returncode == 0, err
    assert time.monotonic() - t0 < 2.0
    saved = json.loads((tmp_path / "state" / "bus-001.json").read_text())
    assert saved["pipeline"]["tick"] >= 5  # saved on shutdown (the periodic save is 1000 s)
