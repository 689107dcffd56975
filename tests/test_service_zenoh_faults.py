"""Zenoh going wrong around `packtherm run` (as a process): a live service whose port is busy
at start estimates on and publishes once it is free. (A depot router that goes away and
comes back, through TLS and the access-control list: test_zenoh_untrusted_network.py.)"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from service_helpers import (
    lines_until,
    read_subscriber,
    start_subscriber,
)

pytestmark = pytest.mark.slow

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]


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
