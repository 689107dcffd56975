"""The whole onboard service on a real kernel CAN stack (vcan0 in a QEMU VM).

Inside the VM, `packtherm run` reads vcan0 with `interface: socketcan` while can-utils
`canplayer` replays a slice of the bundled candump log onto it, buried in unrelated
traffic to FILLER_FPS frames a second (tests/bus_load_vm.py: the short form of
`bench/bench_bus_load.py --vcan-vm`), and a subscriber process in the VM (plain
eclipse-zenoh) receives the service's payloads over Zenoh on loopback. The inputs the
service saw each second must equal decoding the same log file on the host, the forecasts
must follow their schema, every mapped frame must be seen and used and no other (the
kernel's filters), and the bus must never have gone away.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import yaml
from bus_load import mapped_ids
from bus_load_vm import write_saturated_log
from service_helpers import SUBSCRIBER, check_payload
from test_service_runner import ListSink
from vcan_vm import REPO_ROOT, vcan_vm

from packtherm.drivers.csv_log import read_table
from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner

pytestmark = pytest.mark.vm

__all__ = ["vcan_vm"]

BUNDLED_LOG = REPO_ROOT / "deploy" / "logs" / "bus-route-aggressive-25c.log.gz"
CONFIG = REPO_ROOT / "deploy" / "config" / "default.yaml"
SLICE_S = 20.0
FILLER_FPS = 1000.0  # a busy bus, modest under software emulation (the bench: 4,000)
VM_TIMEOUT_S = 420.0
ENDPOINT = "tcp/127.0.0.1:7447"


def write_slice(out: Path) -> int:
    """The first SLICE_S seconds of the bundled log as a plain candump file; line count."""
    lines = []
    with gzip.open(BUNDLED_LOG, "rt") as f:
        for line in f:
            ts = float(line[1 : line.index(")")])
            if not lines:
                t0 = ts
            if ts - t0 >= SLICE_S:
                break
            lines.append(line)
    out.write_text("".join(lines))
    return len(lines)


def vm_config(w: Path) -> Path:
    doc = yaml.safe_load(CONFIG.read_text())
    doc["can"].update(
        interface="socketcan", channel="vcan0", dbc=str(CONFIG.parent / doc["can"]["dbc"])
    )
    doc["zenoh"]["listen"] = [ENDPOINT]
    doc["health"]["every_s"] = 1
    path = w / "vm.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_service_on_socketcan_publishes_what_the_file_decodes(
    vcan_vm: ModuleType, tmp_path: Path
) -> None:
    w = tmp_path
    log = w / "drive.log"
    n_frames = write_slice(w / "slice.log")
    config = load_config(vm_config(w), overrides={"state.dir": str(w / "state")})
    ids = mapped_ids(Runner(config, ListSink(), save_state=False))  # as the guest's service
    n_mapped, n_unrelated = write_saturated_log(log, w / "slice.log", ids, FILLER_FPS, SLICE_S)
    assert n_mapped == n_frames and n_unrelated > 0.9 * FILLER_FPS * SLICE_S - n_frames
    host = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "decode", str(log),
         "--config", str(CONFIG), "--out", str(w / "file.csv")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert host.returncode == 0, host.stderr
    (w / "sub.py").write_text(SUBSCRIBER)
    packtherm = Path(sys.executable).with_name("packtherm")
    script = f"""
set -e
ip link set lo up
{packtherm} run --config {vm_config(w)} --no-state 2> {w}/run.err &
run=$!
until grep -q "publishing on" {w}/run.err; do
    kill -0 $run 2>/dev/null || {{ cat {w}/run.err >&2; exit 3; }}
    sleep 0.2
done
{sys.executable} {w}/sub.py {ENDPOINT} 'vehicle/bus-001/bms/thermal/**' 600 > {w}/sub.out 2> {w}/sub.err &
sub=$!
until grep -q ready {w}/sub.out; do
    kill -0 $sub 2>/dev/null || {{ cat {w}/sub.err >&2; exit 4; }}
    sleep 0.2
done
canplayer -I {log}
sleep 4
kill -TERM $run
wait $run
kill $sub
"""
    result = vcan_vm.run_in_vm(
        ["sh", "-c", script], str(REPO_ROOT), VM_TIMEOUT_S, writable_dir=str(w)
    )
    assert result.returncode == 0, (result.stdout, result.stderr, (w / "run.err").read_text())
    samples = [json.loads(line) for line in (w / "sub.out").read_text().splitlines()]
    got = {}
    for s in samples:
        if "payload" in s:
            got.setdefault(s["key"].rsplit("/", 1)[-1], []).append(json.loads(s["payload"]))
    forecasts = got.get("forecast", [])
    assert len(forecasts) >= SLICE_S - 4  # about one a second of the replay
    for f in forecasts[-3:]:
        check_payload("forecast", f)
    # the inputs of every second the frames filled equal decoding the file on the host
    file = read_table(w / "file.csv", ["time_s", "current_a", "voltage_v", "temp_c"],
                      optional_empty=("speed_kmh", "accel_mps2", "accel_pedal_pct", "soc_pct",
                                      "temp_c", "ambient_c", "current_a", "voltage_v"))  # fmt: skip
    live = [e for e in got["estimate"] if e["current_a"] is not None]
    t0 = live[0]["timestamp_unix_s"]
    compared, differ = 0, []
    for e in live:
        k = round(e["timestamp_unix_s"] - t0)
        if k >= len(file["time_s"]) or abs(e["timestamp_unix_s"] - t0 - k) > 1e-3:
            continue
        same = (
            e["current_a"] == pytest.approx(file["current_a"][k], abs=0.01)
            and e["voltage_v"] == pytest.approx(file["voltage_v"][k], abs=0.01)
            and e["temp_sensor_c"] == pytest.approx(file["temp_c"][k], abs=0.001)
        )
        if not same:
            differ.append((k, e["current_a"], float(file["current_a"][k])))
        compared += 1
    assert compared >= SLICE_S - 4
    # canplayer replays with the log's timing inside a software-emulated VM; on a loaded host
    # its sleeps can slip a frame across a second boundary, and that second's mean then
    # differs (seen once in CI, at second 16: 98.85 A against the file's 96.38). Every
    # frame still arrives (frames_seen below); a decoding or mapping error would differ in
    # every second, not in one or two.
    assert len(differ) <= max(2, compared // 10), differ
    health = got["health"][-1]
    check_payload("health", health)
    # every mapped frame seen and used, none of the unrelated ones (the kernel's filters)
    assert health["can"]["frames_seen"] == health["can"]["frames_used"] == n_frames
    assert health["can"]["bus_episodes"] == 0
