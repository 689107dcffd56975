"""A saturated bus for ten minutes: a live service loses no mapped frame; its CPU share.

    python bench/bench_bus_load.py [--seconds 600] [--fps 4000] [--out bench/results/bus_load.json]
    python bench/bench_bus_load.py --vcan-vm [--seconds 600] [--fps 4000]   # as root

The long form of tests/test_service_load.py's saturated bus (the same run, tests/bus_load.py
`saturate`): a `Runner` on a python-can virtual bus, the bundled drive's frames at their
own pace buried in unrelated traffic to `--fps` frames a second in all (~500 kbit/s at
4,000 frames/s of 8 bytes). Asserted, and written with the figures: every mapped frame
seen and used (lost = 0), no unrelated frame decoded, a tick each second of the run.
Reported: the frames' rate as sent, the service's CPU share of one core (the process's
CPU time less the sender thread's), the sender's.

`--vcan-vm` runs the same on the real kernel SocketCAN path, `vcan0` in the QEMU VM of
tools/vcan-vm (tests/bus_load_vm.py; writes bench/results/bus_load_vcan_vm.json): the
service reads with `can.interface: socketcan` and the kernel's filters, can-utils
`canplayer` (a process of its own) plays the traffic, a frame every 1/fps s. Also
asserted: the guest kept the rate, the kernel dropped nothing (vcan0 rx_dropped, the
backlog's drops). CPU shares are of the guest's one emulated vCPU.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bus_load import figures, saturate  # noqa: E402
from bus_load_vm import saturate_in_vm  # noqa: E402
from report import RESULTS, Row, arguments, report  # noqa: E402
from service_helpers import BUNDLED_LOG  # noqa: E402
from test_service_runner import ListSink, make_config  # noqa: E402


def on_virtual_bus(fps: float, seconds: float) -> dict:
    """The saturated run on a python-can virtual bus, in this process."""
    with tempfile.TemporaryDirectory() as tmp:
        channel = f"saturated-{time.monotonic_ns()}"
        config = make_config(Path(tmp), **{"can.interface": "virtual", "can.channel": channel})
        sink = ListSink()
        run = saturate(config, sink, BUNDLED_LOG, fps, seconds)
    return {"figures": figures(run, [p["tick"] for p in sink.of("estimate")]),
            "can": run.counters}  # fmt: skip


def rows(fig: dict, cpu: str) -> list[Row]:
    """The table both runs print; `cpu`: what the CPU shares are of."""
    sent, mapped = fig["frames_sent"], fig["mapped_sent"]
    return [
        ("saturated bus", f"{fig['seconds']:.0f} s",
         f"{sent:,} frames, {fig['frames_per_s']:,.0f} frames/s as sent"),
        ("mapped frames", f"{mapped:,}", f"1 in {sent / max(mapped, 1):.0f}"),
        ("mapped frames lost", f"{fig['mapped_lost']}", f"{fig['frames_used']:,} seen and used"),
        ("unrelated frames decoded", f"{fig['frames_seen'] - mapped}",
         f"of {fig['unrelated_sent']:,} (dropped by the bus filters)"),
        ("ticks", f"{fig['ticks']}",
         f"{fig['estimates_published']} estimates published, 1..n in order"
         + ("" if fig["ticks_in_order"] else ": NOT in order")),
        ("service CPU", f"{100 * fig['service_cpu_share']:.1f} %", cpu),
        ("sender CPU", f"{100 * fig['sender_cpu_share']:.1f} %", cpu.split(" (")[0]),
    ]  # fmt: skip


def main() -> int:
    ap = arguments(__doc__, "bus_load.json")
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--fps", type=float, default=4000.0)
    ap.add_argument("--vcan-vm", action="store_true", help="on vcan0 in the QEMU VM (root)")
    args = ap.parse_args()
    if args.vcan_vm and args.out == RESULTS / "bus_load.json":  # --out left at its default
        args.out = RESULTS / "bus_load_vcan_vm.json"
    if args.vcan_vm:
        with tempfile.TemporaryDirectory() as tmp:
            run = saturate_in_vm(BUNDLED_LOG, args.fps, args.seconds, Path(tmp))
    else:
        run = on_virtual_bus(args.fps, args.seconds)
    fig, c = run["figures"], run["can"]
    checks = {
        "mapped_lost": fig["mapped_lost"] == 0,
        "only_mapped_seen": c["frames_seen"] == fig["mapped_sent"],
        "saturated": fig["frames_sent"] >= 0.9 * args.fps * args.seconds,
        "ticks": fig["ticks_in_order"] and fig["estimates_published"] >= args.seconds,
    }
    table = rows(fig, "of one core (process less the sender)")
    if args.vcan_vm:
        k = run["kernel"]
        checks |= {
            "played": run["canplayer_rc"] == 0 and k["vcan0_tx_packets"] == fig["frames_sent"],
            "kept_rate": fig["frames_per_s"] >= 0.98 * args.fps,
            "kernel_dropped_none": k["vcan0_rx_dropped"] == 0 and k["softnet_dropped"] == 0,
        }
        table = rows(fig, "of the guest's vCPU (the service's process; canplayer apart)")
        table.append(("kernel: vcan0", f"{k['vcan0_tx_packets']:,}",
                      f"frames sent on it, {k['vcan0_rx_dropped']} rx dropped, "
                      f"{k['softnet_dropped']} backlog drops"))  # fmt: skip
    results = {
        "settings": {"seconds": args.seconds, "fps": args.fps, "log": BUNDLED_LOG.name,
                     "bus": "vcan0 in the QEMU VM" if args.vcan_vm else "python-can virtual"},
        **run,
        "pass": checks,
    }  # fmt: skip
    return report(results, table, args.out)


if __name__ == "__main__":
    sys.exit(main())
