"""The saturated bus (tests/bus_load.py) on the real kernel SocketCAN path: `vcan0` in the
QEMU VM of tools/vcan-vm, for bench/bench_bus_load.py --vcan-vm.

On the host, `saturate_in_vm` writes the traffic as a candump file (`write_saturated_log`:
a frame every 1/fps s, the bundled drive's mapped frames at their own pace, unrelated
filler in every other slot), boots the VM and runs this file in it. In the guest, `main`
runs a live service (a `Runner` with `can.interface: socketcan`, `can.channel: vcan0`,
the kernel filtering by the service's `can_filters`) while can-utils `canplayer`, a
process of its own, plays the file onto vcan0 (a Python sender would not keep up under
software emulation), and prints one JSON line: the run's figures and the kernel's
counters (vcan0's statistics, /proc/net/softnet_stat drops, /proc/net/can/stats).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import can
from bus_load import drive, figures, filler_pool, mapped_ids
from test_service_runner import ListSink, make_config
from vcan_vm import REPO_ROOT, load_runner

from packtherm.service.onboard.runner import Runner

LOG_START_S = 1.7e9  # the played file's clock; canplayer keeps only the gaps
GUEST_BOOT_S = 300.0  # VM boot, the guest's imports (~1 min) and the service's start


def frame_text(msg: can.Message) -> str:
    """`msg` as a candump -L frame: ID#DATA (3 hex digits for a standard ID, 8 extended)."""
    arb = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"{arb}#{msg.data.hex().upper()}"


def write_saturated_log(out: Path, drive_log: Path, mapped: set[int], fps: float,
                        seconds: float, seed: int = 1) -> tuple[int, int]:  # fmt: skip
    """A candump file on vcan0 with a frame every 1/fps s for `seconds`: in each slot the
    next of `drive_log`'s frames if it is due (at its own time: their own pace), else
    unrelated filler (IDs not in `mapped`); returns (mapped frames, unrelated frames)."""
    frames = iter(can.LogReader(str(drive_log)))
    pool = [frame_text(m) for m in filler_pool(random.Random(seed), mapped)]
    nxt: can.Message | None = next(frames)
    f0 = nxt.timestamp
    n_mapped = n_unrelated = 0
    with out.open("w") as f:
        for j in range(round(fps * seconds)):
            t = j / fps
            if nxt is not None and nxt.timestamp - f0 <= t:
                t, text = nxt.timestamp - f0, frame_text(nxt)
                nxt = next(frames, None)
                n_mapped += 1
            else:
                text = pool[n_unrelated % len(pool)]
                n_unrelated += 1
            f.write(f"({LOG_START_S + t:.6f}) vcan0 {text}\n")
    return n_mapped, n_unrelated


class PlayedSender:
    """can-utils `canplayer` playing a saturated log onto vcan0, as a process of its own
    (so none of the service process's CPU time is the sender's)."""

    in_process_cpu_s = 0.0

    def __init__(self, log: Path, mapped: int, unrelated: int, seconds: float) -> None:
        self.log, self.seconds = log, seconds
        self.mapped_sent, self.unrelated_sent = mapped, unrelated  # as played when rc == 0
        self.cpu_s = self.wall_s = 0.0
        self.returncode: int | None = None

    def start(self) -> None:
        self._t0, self._cpu0 = time.monotonic(), sum(os.times()[2:4])
        self._proc = subprocess.Popen(["canplayer", "-I", str(self.log)])

    def join(self, timeout: float | None = None) -> None:
        self.returncode = self._proc.wait(timeout)
        self.wall_s = time.monotonic() - self._t0
        self.cpu_s = sum(os.times()[2:4]) - self._cpu0  # the waited-for child's CPU


def kernel_counters() -> dict[str, int]:
    """vcan0's statistics, the backlog drops (softnet_stat) and the CAN core's frames."""
    stats = Path("/sys/class/net/vcan0/statistics")
    out = {f"vcan0_{k}": int((stats / k).read_text())
           for k in ("tx_packets", "rx_packets", "rx_dropped", "tx_dropped")}  # fmt: skip
    softnet = Path("/proc/net/softnet_stat").read_text().splitlines()
    out["softnet_dropped"] = sum(int(line.split()[1], 16) for line in softnet)
    can_stats = Path("/proc/net/can/stats").read_text()
    for key in ("TXF", "RXF", "RXMF"):
        found = re.search(rf"(\d+) [a-z ]+\({key}\)", can_stats)
        out[f"can_{key}"] = int(found.group(1)) if found else -1
    return out


def main() -> int:
    """In the guest: the service on vcan0 while canplayer plays the file; one JSON line."""
    ap = argparse.ArgumentParser(description="the saturated bus on vcan0 (in the VM)")
    ap.add_argument("log", type=Path)
    ap.add_argument("--mapped", type=int, required=True)
    ap.add_argument("--unrelated", type=int, required=True)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--mapped-ids", required=True, help="the IDs the file was written for")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        config = make_config(Path(tmp), **{"can.interface": "socketcan", "can.channel": "vcan0"})
        sink = ListSink()
        runner = Runner(config, sink, save_state=False)
        if sorted(mapped_ids(runner)) != json.loads(args.mapped_ids):
            raise SystemExit("the guest's service maps other IDs than the file was written for")
        sender = PlayedSender(args.log, args.mapped, args.unrelated, args.seconds)
        before = kernel_counters()
        run = drive(runner, sender)
        after = kernel_counters()
    ticks = [p["tick"] for p in sink.of("estimate")]
    kernel = {k: after[k] - before[k] for k in after}
    result = {"figures": figures(run, ticks), "can": run.counters, "kernel": kernel,
              "canplayer_rc": sender.returncode}  # fmt: skip
    print(json.dumps(result))
    return 0


def saturate_in_vm(drive_log: Path, fps: float, seconds: float, work: Path) -> dict[str, Any]:
    """The saturated bus on the VM's vcan0 for `seconds` at `fps`; the guest's result
    (`main`) and the VM's own times. `work`: a host directory for the played file."""
    config = make_config(work, **{"can.interface": "socketcan", "can.channel": "vcan0"})
    ids = mapped_ids(Runner(config, ListSink(), save_state=False))
    played = work / "saturated.log"
    n_mapped, n_unrelated = write_saturated_log(played, drive_log, ids, fps, seconds)
    argv = [sys.executable, str(Path(__file__).resolve()), str(played),
            "--mapped", str(n_mapped), "--unrelated", str(n_unrelated),
            "--seconds", str(seconds), "--mapped-ids", json.dumps(sorted(ids))]  # fmt: skip
    vm = load_runner().run_in_vm(argv, str(REPO_ROOT), seconds + GUEST_BOOT_S)
    if vm.returncode != 0:
        raise RuntimeError(f"the VM run failed ({vm.returncode}): {vm.stderr[-2000:]}")
    result = json.loads(vm.stdout.splitlines()[-1])
    result["vm"] = {"wall_s": vm.wall_s, "console_log": str(vm.console_log_path)}
    return result


if __name__ == "__main__":
    sys.exit(main())
