"""Fuzzed CAN logs and frames through the whole service for ten minutes.

    python bench/bench_fuzz.py [--minutes 10] [--out bench/results/fuzz.json]

The long form of tests/test_fuzz_service.py (the same runs, tests/fuzz_inputs.py): seed
after seed until the time is up, a fuzzed candump log replayed unpaced, then fuzzed frames
handed over as a driver would, each a random window of the bundled drive (300 s of log,
up to 20,000 frames) at a random rate of hostile lines (5-50 %): random bytes, truncated,
oversized, extreme values, wrong DLC, CAN FD, remote and error frames, garbage timestamps,
time reversal. Asserted, and written with the figures: no exception escapes; every payload
strict JSON (a sample of each kind against its schema); every log's lines = frames seen +
unreadable entries, every source's frames given = frames seen, and frames seen = frames
used + frames rejected by reason, run by run.
"""

from __future__ import annotations

import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

import can

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fuzz_inputs import accounted, drive_lines, run_fuzzed_frames, run_fuzzed_log  # noqa: E402
from report import arguments, report  # noqa: E402
from service_helpers import BUNDLED_LOG  # noqa: E402


def main() -> int:
    ap = arguments(__doc__, "fuzz.json")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=28)
    args = ap.parse_args()
    lines = drive_lines(BUNDLED_LOG)
    frames = list(can.LogReader(str(BUNDLED_LOG)))
    per_s = len(lines) / (frames[-1].timestamp - frames[0].timestamp)
    rng = random.Random(args.seed)
    totals: Counter = Counter()
    rejected: Counter = Counter()
    payloads: Counter = Counter()
    escaped: list[str] = []
    unaccounted: list[dict] = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        while time.monotonic() - t0 < 60.0 * args.minutes:
            seed, rate = rng.randrange(2**31), rng.uniform(0.05, 0.5)
            n = int(300 * per_s)
            i = rng.randrange(len(lines) - n)
            try:
                run = run_fuzzed_log(seed, lines[i : i + n], Path(tmp) / "fuzzed.log", rate)
                c = run["health"]["can"]
                totals.update(logs=1, log_lines=run["made"]["lines"], entries=run["made"]["entries"],
                              unreadable=c["unreadable_log_entries"])  # fmt: skip
                read = c["frames_seen"] + c["unreadable_log_entries"]
                if read != run["made"]["entries"] or not accounted(c):
                    unaccounted.append({"log_seed": seed, "rate": rate, "can": c})
                k = rng.randrange(2000, 20000)
                j = rng.randrange(len(frames) - k)
                # (fresh copies: a Message is mutable, and the fuzzer hands them on as they are)
                window = [can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                      data=m.data, is_extended_id=m.is_extended_id)
                          for m in frames[j : j + k]]  # fmt: skip
                fr = run_fuzzed_frames(seed, window, rate)
                cf = fr["health"]["can"]
                totals.update(sources=1, frames_given=fr["given"])
                if cf["frames_seen"] != fr["given"] or not accounted(cf):
                    unaccounted.append({"frames_seed": seed, "rate": rate, "can": cf})
            except Exception:  # what the service let escape: the bench's finding
                escaped.append(f"seed {seed} rate {rate:.3f}: {traceback.format_exc()[-2000:]}")
                continue
            for h in (c, cf):
                totals.update(frames_seen=h["frames_seen"], frames_used=h["frames_used"])
                rejected.update(h["rejected"])
            payloads.update(run["count"])
            payloads.update(fr["count"])
    wall = time.monotonic() - t0
    results = {
        "settings": {"minutes": args.minutes, "seed": args.seed, "log": BUNDLED_LOG.name},
        "figures": {"wall_s": wall, **totals, "rejected": dict(rejected),
                    "rejected_total": sum(rejected.values()), "payloads": dict(payloads),
                    "exceptions_escaped": len(escaped), "runs_unaccounted": len(unaccounted)},
        "escaped": escaped[:10],
        "unaccounted": unaccounted[:10],
        "pass": {"no_exception": not escaped, "accounted": not unaccounted,
                 "ran": totals["logs"] > 0 and totals["sources"] > 0},
    }  # fmt: skip
    rows = [
        ("fuzzed", f"{wall / 60:.1f} min", f"{totals['logs']} logs and {totals['sources']} frame sources"),
        ("log lines", f"{totals['log_lines']:,}", f"{totals['unreadable']:,} unreadable, skipped and counted"),
        ("frames seen", f"{totals['frames_seen']:,}",
         f"{totals['frames_used']:,} used, {sum(rejected.values()):,} rejected by reason"),
        ("payloads published", f"{sum(payloads.values()):,}", "each strict JSON"),
        ("exceptions escaped", f"{len(escaped)}", ""),
        ("runs not accounted for", f"{len(unaccounted)}", "lines = frames + unreadable; seen = used + rejected"),
    ]  # fmt: skip
    rows += [(f"  rejected: {k}", f"{v:,}", "") for k, v in sorted(rejected.items())]
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
