"""CAN ingestion speed: decode + map + 1 Hz sampler, the whole path from a candump file, a busy bus.

    python bench/bench_decode.py [--seconds 600] [--repeats 5]

Writes bench/results/decode.json (`frames_per_s` per case) and prints a table. Medians
over repeats; the machine is shared, so compare the ratios, measured in the same run.
Frames are the bundled DBC's traffic for a synthetic drive (tests/can_synth.py: 50 ms,
100 ms and 1 s messages, ~33 frames per second of drive).

- `cantools_decode_message`: plain `db.decode_message(id, data)` on the in-memory frames,
  the baseline of (a); `ingest_memory` is packtherm's decode + map + sampler on the same
  frames (target: <= 1.5x the baseline's time).
- `logreader_only`: python-can's `LogReader` reading the candump file, nothing else;
  `ingest_log_file`: the whole path file -> LogSource -> decoder -> sampler (target
  >= 100,000 frames/s).
- `busy_*`: the same traffic plus 9 unmapped frames per mapped one (90 % of the bus is
  other ECUs' traffic): in memory, from a file, and over python-can's virtual bus with
  and without `can_filters` for the mapped IDs. The virtual bus filters in Python
  (BusABC.recv), so there filters save nothing.

`--socketcan vcan0` instead measures the kernel filter on a real SocketCAN bus (inside
the vcan VM: `tools/vcan-vm/vcanvm.py`, the host kernel has no CAN): can-utils
`canplayer` puts the busy mix on the bus at `--bus-rate` frames/s (4000 is a saturated
500 kbit/s bus) and packtherm's socketcan source reads it, with and without
`can_filters`; `frames_per_s` there is bus frames per second of the reader's CPU time.
Writes bench/results/decode_socketcan.json (numbers under software emulation: compare
the two cases, not the absolute values). As root, from the repository:

    python3 tools/vcan-vm/vcanvm.py --writable-dir /tmp/out -- .venv/bin/python \\
        bench/bench_decode.py --seconds 60 --socketcan vcan0 --repeats 3 \\
        --out /tmp/out/decode_socketcan.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import can

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from can_synth import DEFAULT_CONFIG, encode_drive, load, synthetic_drive, write_log  # noqa: E402

from packtherm.drivers.bus_source import BusSource  # noqa: E402
from packtherm.drivers.can_decode import Decoder  # noqa: E402
from packtherm.drivers.log_source import LogSource  # noqa: E402
from packtherm.service.onboard.sampler import Sampler, ingest  # noqa: E402

UNMAPPED_PER_MAPPED = 9


def seconds(fn: Callable[[], float | None]) -> float:
    """Wall time of fn(); a case with untimed set-up returns its own measured seconds instead."""
    t0 = time.perf_counter()
    own = fn()
    return time.perf_counter() - t0 if own is None else own


def median_times(
    fns: dict[str, Callable[[], float | None]], repeats: int
) -> dict[str, list[float]]:
    """Run the cases interleaved, `repeats` rounds, so load on the shared machine hits all alike."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(seconds(fn))
    return times


def busy(frames: list[can.Message]) -> list[can.Message]:
    """Interleave unmapped frames (IDs of other ECUs, 11- and 29-bit) between the mapped ones."""
    out = []
    for k, m in enumerate(frames):
        out.append(m)
        for j in range(UNMAPPED_PER_MAPPED):
            ext = j % 3 == 0
            arb = (0x18FEE000 + j) if ext else (0x500 + (k + j) % 64)
            out.append(
                can.Message(
                    timestamp=m.timestamp, arbitration_id=arb, is_extended_id=ext, data=bytes(8)
                )
            )
    return out


class Pipeline:
    """Decoder + sampler as the service builds them (samples kept, as decode does)."""

    def __init__(self, config, db):
        self.samples: list = []
        self.sampler = Sampler(config.signals, config.stale_after_s)
        self.decoder = Decoder(
            db, config.signals, self.sampler.add, on_timeline_reset=self.sampler.shift
        )

    def run(self, frames) -> None:
        self.samples += ingest(frames, self.decoder, self.sampler)


def virtual_bus(config, db, frames: list[can.Message], filtered: bool) -> float:
    """Seconds to receive + decode frames pre-queued on the virtual bus (sends not timed)."""
    channel = f"bench-{uuid.uuid4()}"
    p = Pipeline(config, db)
    filters = p.decoder.can_filters() if filtered else None
    with BusSource("virtual", channel, can_filters=filters, poll_s=0.01) as source:
        with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx:
            for m in frames:
                tx.send(m)
        n_mapped = sum(
            1 for m in frames if m.arbitration_id in {f["can_id"] for f in p.decoder.can_filters()}
        )
        expect = n_mapped if filtered else len(frames)
        t0 = time.perf_counter()
        p.run(itertools.islice(source, expect))
        return time.perf_counter() - t0


def socketcan_bus(config, db, frames: list[can.Message], channel: str, filtered: bool, tmp: Path):
    """Reader CPU seconds for `frames` played onto a SocketCAN channel by canplayer."""
    log = write_log(frames, tmp / "saturated.log")  # logged on vcan0
    p = Pipeline(config, db)
    filters = p.decoder.can_filters() if filtered else None
    with BusSource("socketcan", channel, can_filters=filters, idle_stop_s=1.0) as source:
        player = subprocess.Popen(["canplayer", "-I", str(log), f"{channel}=vcan0"])
        cpu0, wall0 = time.process_time(), time.perf_counter()
        p.run(source)  # until 1 s without frames
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        player.wait()
    c = p.decoder.counters()
    return {
        "bus_frames": len(frames),
        "received": c["frames_seen"],
        "used": c["frames_used"],
        "reader_cpu_s": cpu,
        "wall_s": wall,
        "frames_per_s": len(frames) / cpu,
    }


def socketcan_main(args, config, db, busy_frames: list[can.Message]) -> int:
    n = int(args.bus_rate * args.bus_seconds)
    frames = [
        can.Message(
            timestamp=1.7e9 + i / args.bus_rate, arbitration_id=m.arbitration_id,
            is_extended_id=m.is_extended_id, data=m.data,
        )
        for i, m in enumerate(itertools.islice(itertools.cycle(busy_frames), n))
    ]  # fmt: skip
    tmp = Path(tempfile.mkdtemp(prefix="bench-socketcan-"))
    runs: dict[str, list[dict]] = {
        "socketcan_busy_no_filter": [],
        "socketcan_busy_kernel_filter": [],
    }
    for _ in range(args.repeats):
        runs["socketcan_busy_no_filter"].append(
            socketcan_bus(config, db, frames, args.socketcan, False, tmp)
        )
        runs["socketcan_busy_kernel_filter"].append(
            socketcan_bus(config, db, frames, args.socketcan, True, tmp)
        )
    cases = {}
    for k, rs in runs.items():
        best = sorted(rs, key=lambda r: r["reader_cpu_s"])[len(rs) // 2]  # the median run
        cases[k] = dict(best, cpu_per_bus_second=best["reader_cpu_s"] / args.bus_seconds)
    gain = (
        cases["socketcan_busy_kernel_filter"]["frames_per_s"]
        / cases["socketcan_busy_no_filter"]["frames_per_s"]
    )
    result = {
        "what": "SocketCAN kernel can_filters: reader CPU for a busy bus (90 % unmapped); see bench/bench_decode.py",
        "channel": args.socketcan,
        "bus_rate_frames_per_s": args.bus_rate,
        "bus_seconds": args.bus_seconds,
        "repeats": args.repeats,
        "cases": cases,
        "kernel_filter_cpu_saving": gain,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"{'case':<32}{'bus frames':>11}{'received':>10}{'used':>7}{'reader CPU s':>14}{'frames/s':>11}"
    )
    for k, r in cases.items():
        print(
            f"{k:<32}{r['bus_frames']:>11}{r['received']:>10}{r['used']:>7}{r['reader_cpu_s']:>14.3f}{r['frames_per_s']:>11,.0f}"
        )
    print(
        f"kernel can_filters: reader CPU x{1 / gain:.2f} of unfiltered (x{gain:.1f} frames per CPU s)"
    )
    print(f"wrote {args.out}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=600, help="length of the synthetic drive")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", help="JSON results (default bench/results/decode[_socketcan].json)")
    ap.add_argument(
        "--socketcan", metavar="CHANNEL", help="only the kernel-filter case, on this bus"
    )
    ap.add_argument("--bus-rate", type=float, default=4000.0, help="--socketcan: frames/s")
    ap.add_argument("--bus-seconds", type=float, default=5.0, help="--socketcan: seconds per run")
    args = ap.parse_args()
    args.out = args.out or str(
        HERE / "results" / ("decode_socketcan.json" if args.socketcan else "decode.json")
    )

    config, db = load(DEFAULT_CONFIG)
    frames = encode_drive(config, db, synthetic_drive(n_s=args.seconds))
    pairs = [(m.timestamp, m) for m in frames]
    busy_frames = busy(frames)
    if args.socketcan:
        return socketcan_main(args, config, db, busy_frames)
    busy_pairs = [(m.timestamp, m) for m in busy_frames]
    tmp = Path(tempfile.mkdtemp(prefix="bench-decode-"))
    log = write_log(frames, tmp / "drive.log")
    busy_log = write_log(busy_frames, tmp / "busy.log")

    def cantools_plain(fr=frames):
        decode = db.decode_message
        for m in fr:
            decode(m.arbitration_id, m.data)

    def logreader(path=log):
        for _ in can.LogReader(str(path)):
            pass

    def whole(path):
        p = Pipeline(config, db)
        with LogSource(path) as source:
            p.run(source)

    n, nb = len(frames), len(busy_frames)
    fns = {
        "cantools_decode_message": (n, cantools_plain),
        "ingest_memory": (n, lambda: Pipeline(config, db).run(pairs)),
        "logreader_only": (n, logreader),
        "ingest_log_file": (n, lambda: whole(log)),
        "busy_ingest_memory": (nb, lambda: Pipeline(config, db).run(busy_pairs)),
        "busy_logreader_only": (nb, lambda: logreader(busy_log)),
        "busy_ingest_log_file": (nb, lambda: whole(busy_log)),
    }
    vb = busy_frames[: min(nb, 60_000)]  # the virtual bus deep-copies on send: keep it short
    fns["busy_virtual_bus_no_filter"] = (len(vb), lambda: virtual_bus(config, db, vb, False))
    fns["busy_virtual_bus_can_filters"] = (len(vb), lambda: virtual_bus(config, db, vb, True))
    runs = median_times({k: fn for k, (_, fn) in fns.items()}, args.repeats)
    cases = {k: (nf, statistics.median(runs[k])) for k, (nf, _) in fns.items()}
    rate = {k: nf / t for k, (nf, t) in cases.items()}
    # median of per-round ratios: both sides of a ratio ran back to back
    ratio = statistics.median(
        a / b for a, b in zip(runs["ingest_memory"], runs["cantools_decode_message"], strict=True)
    )
    filter_gain = rate["busy_virtual_bus_can_filters"] / rate["busy_virtual_bus_no_filter"]
    result = {
        "what": "CAN ingestion throughput (frames/s, medians); see bench/bench_decode.py",
        "drive_seconds": args.seconds,
        "repeats": args.repeats,
        "python_can": can.__version__,
        "cases": {
            k: {"frames": nf, "seconds": t, "frames_per_s": rate[k]} for k, (nf, t) in cases.items()
        },
        "ratio_ingest_vs_cantools_decode": ratio,
        "target_ratio_max": 1.5,
        "target_log_file_frames_per_s_min": 100_000,
        "virtual_bus_filter_speedup": filter_gain,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")

    print(f"{'case':<32}{'frames':>9}{'median s':>11}{'frames/s':>12}")
    for k, (nf, t) in cases.items():
        print(f"{k:<32}{nf:>9}{t:>11.4f}{rate[k]:>12,.0f}")
    print(f"ingest_memory / cantools_decode_message time ratio: {ratio:.2f} (target <= 1.5)")
    print(f"ingest_log_file: {rate['ingest_log_file']:,.0f} frames/s (target >= 100,000)")
    print(f"virtual bus, can_filters vs none (busy): x{filter_gain:.2f}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
