"""A saturated bus for ten minutes: a live service loses no mapped frame; its CPU share.

    python bench/bench_bus_load.py [--seconds 600] [--fps 4000] [--out bench/results/bus_load.json]

The long form of tests/test_service_load.py's saturated bus (the same run, tests/bus_load.py
`saturate`): a `Runner` on a python-can virtual bus, the bundled drive's frames at their
own pace buried in unrelated traffic to `--fps` frames a second in all (~500 kbit/s at
4,000 frames/s of 8 bytes). Asserted, and written with the figures: every mapped frame
seen and used (lost = 0), no unrelated frame decoded, a tick each second of the run.
Reported: the frames' rate as sent, the service's CPU share of one core (the process's
CPU time less the sender thread's), the sender's.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bus_load import saturate  # noqa: E402
from report import arguments, report  # noqa: E402
from service_helpers import BUNDLED_LOG  # noqa: E402
from test_service_runner import ListSink, make_config  # noqa: E402


def main() -> int:
    ap = arguments(__doc__, "bus_load.json")
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--fps", type=float, default=4000.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        channel = f"saturated-{time.monotonic_ns()}"
        config = make_config(Path(tmp), **{"can.interface": "virtual", "can.channel": channel})
        sink = ListSink()
        run = saturate(config, sink, BUNDLED_LOG, args.fps, args.seconds)
    s, c = run.sender, run.counters
    ticks = [p["tick"] for p in sink.of("estimate")]
    sent = s.mapped_sent + s.unrelated_sent
    fig = {
        "seconds": s.wall_s,
        "frames_sent": sent,
        "mapped_sent": s.mapped_sent,
        "unrelated_sent": s.unrelated_sent,
        "frames_per_s": sent / s.wall_s,
        "frames_seen": c["frames_seen"],
        "frames_used": c["frames_used"],
        "mapped_lost": s.mapped_sent - c["frames_used"],
        "ticks": run.ticks,
        "estimates_published": len(ticks),
        "service_cpu_s": run.cpu_s,
        "service_cpu_share": run.cpu_share,
        "sender_cpu_share": s.cpu_s / s.wall_s,
    }
    results = {
        "settings": {"seconds": args.seconds, "fps": args.fps, "log": BUNDLED_LOG.name},
        "figures": fig,
        "can": c,
        "pass": {
            "mapped_lost": fig["mapped_lost"] == 0,
            "only_mapped_seen": c["frames_seen"] == s.mapped_sent,
            "saturated": sent >= 0.9 * args.fps * args.seconds,
            "ticks": ticks == list(range(1, len(ticks) + 1)) and len(ticks) >= args.seconds,
        },
    }
    rows = [
        ("saturated bus", f"{s.wall_s:.0f} s",
         f"{sent:,} frames, {fig['frames_per_s']:,.0f} frames/s as sent"),
        ("mapped frames", f"{s.mapped_sent:,}", f"1 in {sent / max(s.mapped_sent, 1):.0f}"),
        ("mapped frames lost", f"{fig['mapped_lost']}", f"{c['frames_used']:,} seen and used"),
        ("unrelated frames decoded", f"{c['frames_seen'] - s.mapped_sent}",
         f"of {s.unrelated_sent:,} (dropped by the bus filters)"),
        ("ticks", f"{run.ticks}", f"{len(ticks)} estimates published, 1..n in order"),
        ("service CPU", f"{100 * run.cpu_share:.1f} %", "of one core (process less the sender)"),
        ("sender CPU", f"{100 * fig['sender_cpu_share']:.1f} %", "of one core"),
    ]  # fmt: skip
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
