"""packtherm's socketcan source on a real kernel CAN stack (issue 5).

Inside the vcan VM, `packtherm decode --interface socketcan --channel vcan0` listens while
can-utils `canplayer` replays a slice of the bundled candump log onto vcan0; the 1 Hz
samples it writes must equal those from decoding the same log file on the host.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from vcan_vm import REPO_ROOT, vcan_vm

pytestmark = pytest.mark.vm

__all__ = ["vcan_vm"]

BUNDLED_LOG = REPO_ROOT / "deploy" / "logs" / "bus-route-aggressive-25c.log.gz"
CONFIG = REPO_ROOT / "deploy" / "config" / "default.yaml"
SLICE_S = 12.0
VM_TIMEOUT_S = 300.0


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


def test_live_socketcan_decode_equals_file_decode(vcan_vm: ModuleType, tmp_path: Path) -> None:
    log = tmp_path / "drive.log"
    n_frames = write_slice(log)
    host = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "decode", str(log),
         "--config", str(CONFIG), "--out", str(tmp_path / "file.csv")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert host.returncode == 0, host.stderr
    packtherm = Path(sys.executable).with_name("packtherm")
    w = tmp_path
    script = f"""
set -e
{packtherm} decode --config {CONFIG} --interface socketcan --channel vcan0 \\
    --idle-exit 2 --seconds 200 --out {w}/live.csv --json > {w}/live.json 2> {w}/live.err &
pid=$!
until grep -q "listening on socketcan vcan0" {w}/live.err; do
    kill -0 $pid 2>/dev/null || {{ cat {w}/live.err >&2; exit 3; }}
    sleep 0.1
done
canplayer -I {log}
wait $pid
"""
    result = vcan_vm.run_in_vm(
        ["sh", "-c", script], str(REPO_ROOT), VM_TIMEOUT_S, writable_dir=str(w)
    )
    assert result.returncode == 0, (result.stdout, result.stderr, (w / "live.err").read_text())
    live = (w / "live.csv").read_text()
    assert live.count("\n") > SLICE_S - 3  # one row a second
    assert live == (w / "file.csv").read_text()
    counters = json.loads((w / "live.json").read_text())
    assert counters["frames_seen"] == n_frames
    assert counters["bus_episodes"] == 0
