"""The shipped deploy/zenoh/ examples on a network nobody trusts, with throwaway certificates:
a vehicle (`packtherm run`) connects to a depot router over TLS with mutual
authentication, the router's access-control list lets it publish under its own prefix
only, and a depot client subscribes. Through the ACL the late-joining depot client gets the
vehicle's cached history at once, and after the router goes away and comes back its miss
detection accounts for the gap. A client without a certificate, or with one from another
CA, is refused; one with another vehicle's certificate cannot publish a forecast the depot
receives (and can publish its own: the ACL is not simply shut)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from service_helpers import (
    REPO,
    Lines,
    account,
    cut_log,
    free_port,
    start_depot_subscriber,
)
from tls_certs import fleet

from packtherm.drivers.zenoh_session import ZenohSettings

pytestmark = pytest.mark.slow

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]
EXAMPLES = REPO / "deploy" / "zenoh"
ROGUE = r"""
import json, sys, time, zenoh
config, key, vehicle = sys.argv[1], sys.argv[2], sys.argv[3]
try:
    session = zenoh.open(zenoh.Config.from_file(config))
except zenoh.ZError as exc:
    print(json.dumps({"opened": False, "error": str(exc)[:200]}), flush=True)
    sys.exit(0)
pub = session.declare_publisher(key)
for k in range(30):
    pub.put(json.dumps({"schema": "packtherm.forecast/1", "vehicle_id": vehicle, "tick": -1}))
    time.sleep(0.1)
print(json.dumps({"opened": True}), flush=True)
session.close()
"""


def example(name: str, out: Path, certs: Path, endpoint: str, **cert_files: str) -> Path:
    """A deploy/zenoh/ example as shipped, its placeholders filled in for this test."""
    text = (EXAMPLES / name).read_text()
    text = text.replace("/etc/packtherm/tls/", f"{certs}/")
    text = text.replace("tls/0.0.0.0:7447", endpoint).replace("tls/depot.example:7447", endpoint)
    for old, new in cert_files.items():
        text = text.replace(f"{certs}/{old}", f"{certs}/{new}")
    path = out / name
    path.write_text(text)
    return path


def rogue(config: Path, key: str, vehicle: str) -> subprocess.Popen:
    """A client with `config` putting 30 fake forecasts on `key` (prints whether it opened)."""
    return subprocess.Popen([sys.executable, "-c", ROGUE, str(config), key, vehicle],
                            stdout=subprocess.PIPE, text=True)  # fmt: skip


def said(proc: subprocess.Popen) -> dict:
    out, _ = proc.communicate(timeout=60)
    return json.loads(out.strip().splitlines()[-1])


def test_the_shipped_examples_authenticate_and_confine_each_vehicle(tmp_path):
    certs = fleet(tmp_path / "tls")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    conf = tmp_path / "conf"
    conf.mkdir()
    router_conf = example("router.json5", conf, certs, endpoint)
    vehicle_conf = example("vehicle.json5", conf, certs, endpoint)
    depot_conf = example("depot.json5", conf, certs, endpoint)
    for cn, file in (("bus-002", "bus-002"), ("nocert", None), ("rogue", "rogue")):
        text = depot_conf.read_text()
        if file is None:  # no client certificate at all
            text = re.sub(r"\s*connect_(certificate|private_key): .*\n", "\n", text)
        else:
            text = text.replace(f"{certs}/depot.", f"{certs}/{file}.")
        (conf / f"{cn}.json5").write_text(text)
    log = cut_log(tmp_path / "l.log", 0.0, 320.0)  # 16 s at 20x

    def router() -> subprocess.Popen:
        return subprocess.Popen([*PACKTHERM, "router", "--zenoh-config", str(router_conf)],
                                stderr=subprocess.DEVNULL)  # fmt: skip

    depot = router()
    run = subprocess.Popen(
        [*PACKTHERM, "run", "--log", str(log), "--speed", "20", "--no-state", "--vehicle-id",
         "bus-001", "--zenoh-config", str(vehicle_conf), "--listen",
         f"tcp/127.0.0.1:{free_port()}"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    watcher = start_depot_subscriber(depot_conf, "vehicle/bus-001/bms/thermal/forecast", False)
    # the late joiner's session opens now; it subscribes at tick 30, while tick 1 is still
    # in the vehicle's cache of 60 (3 s at 20x: less than a process start on a loaded machine)
    sub = start_depot_subscriber(depot_conf, "vehicle/*/bms/thermal/forecast", on_go=True)
    try:
        got = Lines(sub.stdout)
        got.wait_for('"session"', 60.0)
        seen = Lines(watcher.stdout)
        while json.loads(seen.lines[seen.wait_for('"tick"', 60.0, len(seen.lines))])["tick"] < 30:
            pass  # the vehicle published 30 forecasts: now a depot client joins
        joined_at = json.loads(seen.lines[-1])["tick"]
        assert sub.stdin is not None
        sub.stdin.write("go\n")
        sub.stdin.flush()
        watcher.kill()
        got.wait_for('"tick": 1}', 30.0)  # the history has come (tick 1 is in the cache)
        depot.kill()  # the router goes away for 4 s (80 ticks at 20x; the cache holds 60)
        depot.wait()
        time.sleep(4.0)
        depot = router()
        got.wait_for('"missed"', 30.0)  # back, and the gap counted
        key = "vehicle/bus-001/bms/thermal/forecast"
        clients = [rogue(conf / "nocert.json5", key, "rogue"),
                   rogue(conf / "rogue.json5", key, "rogue"),
                   rogue(conf / "bus-002.json5", key, "fake"),
                   rogue(conf / "bus-002.json5", key.replace("001", "002"), "bus-002")]  # fmt: skip
        nocert, other_ca, impostor, own = (said(c) for c in clients)
        run.send_signal(signal.SIGTERM)  # the replay has made its point
        _, err = run.communicate(timeout=60)
        got.quiet(2.0, 20.0)  # what was on its way has arrived
    finally:
        for p in (run, depot, watcher, sub):
            if p is not None:
                p.kill()
                p.wait()
    assert run.returncode == 0, err
    published = int(re.search(r"(\d+) forecasts published", err).group(1))
    records = [json.loads(line) for line in got.lines if '"tick"' in line]
    mine = [r for r in records if r["key"] == "vehicle/bus-001/bms/thermal/forecast"]
    assert [r["vehicle_id"] for r in mine] == ["bus-001"] * len(mine)  # the impostor's: none
    assert {r["vehicle_id"] for r in records} == {"bus-001", "bus-002"}  # bus-002's own: through
    assert not nocert["opened"] and not other_ca["opened"], (nocert, other_ca)
    assert impostor["opened"] and own["opened"]
    # history through the ACL: what the vehicle had published before the client joined
    # came from its cache (the @adv/ keys)
    ticks, missed = account([line for line in got.lines if "bus-001" in line or "missed" in line])
    assert set(range(1, joined_at + 1)) <= set(ticks)
    # miss detection through the ACL: the outage is counted, nothing else is lost
    assert missed > 0 and len(ticks) == len(set(ticks))
    lost = sorted(set(range(1, published + 1)) - set(ticks))
    assert len(ticks) + missed == published, (lost, missed)
    assert max(ticks) == published


def test_the_default_session_stays_on_loopback():
    conf = json.loads(ZenohSettings().zenoh_config().get_json("listen/endpoints"))
    assert conf == ["tcp/127.0.0.1:7447"]
    scouting = ZenohSettings().zenoh_config().get_json("scouting/multicast/enabled")
    assert json.loads(scouting) is False
