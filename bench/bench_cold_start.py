"""What a paced tick's cold start costs: numpy work after an idle, hot and cold.

    python bench/bench_cold_start.py [--idle-ms 30] [--repeat 60] [--out bench/results/cold_start.json]

A paced tick starts after the loop idled (tens of ms in a 20x replay, most of a second
live), and on this project's VM it runs several times slower than the same tick back to
back (bench_subscribers.py). This bench says where that goes. Each workload is timed hot
(200 runs back to back) and cold (each run after `--idle-ms` of sleep), medians reported:

- nothing at all (the wake-up itself);
- forty Python float operations (the interpreter's own loop);
- one numpy operation on a small array, forty times (one code path, touched forty times);
- forty different numpy operations on the same arrays, once each (forty code paths).

If the cold cost follows the number of distinct numpy code paths rather than the number
of operations, a tick is made faster cold by touching fewer kinds of operation, not
fewer operations. Checked: every median is finite and positive (the figures are
measurements, not pass/fail targets).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
from report import arguments, report

V = np.linspace(0.1, 2.0, 21)  # the size of the estimator's sigma-point columns
W = np.linspace(2.0, 0.1, 21)
M = np.linspace(0.0, 1.0, 210).reshape(21, 10)


def nothing() -> None:
    return None


def python_floats() -> float:
    a = 1.0001
    for _ in range(40):
        a = a * 1.0001 + math.exp(-a)
    return a


def one_path_forty_times() -> None:
    for _ in range(40):
        _ = V * W


def forty_paths() -> None:
    v, w = V, W
    _ = (v * w, v + w, v - w, v / w, np.exp(v), np.sqrt(v), np.maximum(v, w), np.minimum(v, w))
    _ = (v.sum(), v.copy(), np.abs(v), v > w, np.expm1(v), np.log(v), v @ w, M.T @ v)
    _ = (v.mean(), np.where(v > w, v, w), np.clip(v, 0, 1), np.cumsum(v), v**2, -v, v * 2.0)
    _ = (np.add(v, 1.0), v.max(), v.argmax(), np.isfinite(v).all(), v[3:8], v.tolist())
    _ = (np.full(21, 1.0), np.empty(21), np.zeros(21), np.concatenate([v, w]))
    _ = (np.stack([v, w]), v.reshape(3, 7), np.dot(v, w), float(v[0]), v.astype(np.float32))
    _ = np.round(v, 3)


WORKLOADS: dict[str, Callable[[], object]] = {
    "nothing": nothing,
    "40 Python float operations": python_floats,
    "1 numpy operation, 40 times": one_path_forty_times,
    "40 different numpy operations": forty_paths,
}


def median_us(fn: Callable[[], object], runs: int, idle_s: float) -> float:
    times = []
    for _ in range(runs):
        if idle_s:
            time.sleep(idle_s)
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> int:
    ap = arguments(__doc__, "cold_start.json")
    ap.add_argument("--idle-ms", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=60)
    args = ap.parse_args()
    figures = {}
    for name, fn in WORKLOADS.items():
        hot = median_us(fn, 200, 0.0)
        cold = median_us(fn, args.repeat, args.idle_ms / 1e3)
        figures[name] = {"hot_us": hot, "cold_us": cold, "cold_over_hot": cold / hot}
    paths = figures["40 different numpy operations"]["cold_us"]
    same = figures["1 numpy operation, 40 times"]["cold_us"]
    figures["cold cost per extra numpy code path_us"] = (paths - same) / 39.0
    results = {
        "settings": {"idle_ms": args.idle_ms, "repeat": args.repeat},
        "figures": figures,
        "pass": {"finite": all(
            math.isfinite(v["cold_us"]) and v["cold_us"] > 0 for k, v in figures.items()
            if isinstance(v, dict)
        )},
    }  # fmt: skip
    rows = [
        (name, f"{f['hot_us']:.1f} / {f['cold_us']:.1f} us", f"cold {f['cold_over_hot']:.1f}x hot")
        for name, f in figures.items()
        if isinstance(f, dict)
    ]
    rows.append(("each numpy code path beyond the first, cold",
                 f"{figures['cold cost per extra numpy code path_us']:.1f} us",
                 f"after {args.idle_ms:g} ms idle"))  # fmt: skip
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
