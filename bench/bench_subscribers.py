"""Ten subscribers and a late joiner on loopback: each gets every forecast; tick p50/p99.

    python bench/bench_subscribers.py [--log-s 1200] [--speed 20] [--out bench/results/subscribers.json]

The long form of tests/test_service_load.py's fan-out (the same run, tests/bus_load.py
`fan_out`): the bundled drive's first `--log-s` seconds replayed at `--speed` into a Zenoh
peer on loopback, ten subscribers connected before the first tick and one more at tick 30,
the tick times kept (from the sample to the last put). The same replay with no subscriber
gives the baseline. Checked, and written with the figures: every subscriber received every
forecast published (the late joiner from its history), none twice, none counted missed.
Reported (measured, not a pass/fail of the run's checks): tick p50/p99 with and without
the subscribers, their ratio, against the target p99 <= 2 ms; the same replay unpaced
(no idle between ticks); and one `Tecm.step` measured in the same run, hot and paced
(after the same idle as each tick): a paced tick starts cold, and the paced step shows
what that costs on this machine.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bench_service import tecm_step_us  # noqa: E402
from bus_load import FannedOut, fan_out  # noqa: E402
from report import arguments, report  # noqa: E402
from service_helpers import cut_log, free_port  # noqa: E402
from test_service_runner import make_config  # noqa: E402

from packtherm.drivers.zenoh_session import ZenohSettings  # noqa: E402

TARGET_P99_MS = 2.0


def replay(work: Path, log: Path, speed: float, subscribers: int, late: int | None) -> FannedOut:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = replace(make_config(work), zenoh=ZenohSettings(listen=(endpoint,)))
    return fan_out(config, log, speed, subscribers, late_tick=late, keep_tick_times=True)


def ticks_ms(run: FannedOut) -> dict:
    total = np.array(run.stats.tick_total_s) * 1e3
    return {"ticks": run.stats.ticks, "tick_p50_ms": float(np.percentile(total, 50)),
            "tick_p99_ms": float(np.percentile(total, 99)), "tick_max_ms": float(total.max())}  # fmt: skip


def main() -> int:
    ap = arguments(__doc__, "subscribers.json")
    ap.add_argument("--log-s", type=float, default=1200.0)
    ap.add_argument("--speed", type=float, default=20.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        log = cut_log(work / "drive.log", 0.0, args.log_s)
        alone = replay(work, log, args.speed, subscribers=0, late=None)
        run = replay(work, log, args.speed, subscribers=10, late=30)
        step_us = tecm_step_us()
        unpaced = replay(work, log, 0.0, subscribers=0, late=None)
        paced_step_us = tecm_step_us(n=200, gap_s=1.0 / args.speed if args.speed > 0 else 0.0)
    each = [{"received": len(t), "distinct": len(set(t)),
             "missing": len(set(run.published) - set(t))} for t in run.got]  # fmt: skip
    with_subs, base, hot = ticks_ms(run), ticks_ms(alone), ticks_ms(unpaced)
    fig = {
        "subscribers": len(run.got),
        "forecasts_published": len(run.published),
        "received_min": min(e["received"] for e in each),
        "missing_total": sum(e["missing"] for e in each),
        "duplicates_total": sum(e["received"] - e["distinct"] for e in each),
        "missed_counted": run.missed,
        "with_subscribers": with_subs,
        "no_subscriber": base,
        "no_subscriber_unpaced": hot,
        "p99_ratio": with_subs["tick_p99_ms"] / base["tick_p99_ms"],
        "p50_ratio": with_subs["tick_p50_ms"] / base["tick_p50_ms"],
        "tecm_step_us": step_us,
        "p99_in_tecm_steps": with_subs["tick_p99_ms"] * 1e3 / step_us,
        "tecm_step_paced_us": paced_step_us,
        "p99_in_paced_tecm_steps": with_subs["tick_p99_ms"] * 1e3 / paced_step_us,
    }
    results = {
        "settings": {"log_s": args.log_s, "speed": args.speed, "late_joiner_at_tick": 30},
        "figures": fig,
        "subscribers": each,
        "target": {"tick_p99_ms": TARGET_P99_MS},
        "meets_target": with_subs["tick_p99_ms"] <= TARGET_P99_MS,
        "pass": {"every_forecast_each": fig["missing_total"] == 0 and fig["duplicates_total"] == 0
                 and run.missed == 0 and len(run.got) == 11},
    }  # fmt: skip
    rows = [
        ("subscribers", f"{len(run.got)}", "ten before the first tick, one at tick 30"),
        ("forecasts published", f"{len(run.published):,}",
         f"{args.log_s:.0f} s of log at {args.speed:g}x"),
        ("missing, duplicated, missed", f"{fig['missing_total']}, {fig['duplicates_total']}, {run.missed}",
         "over all subscribers"),
        ("tick p50 / p99, 11 subscribers", f"{with_subs['tick_p50_ms']:.3f} / {with_subs['tick_p99_ms']:.3f} ms",
         f"target p99 <= {TARGET_P99_MS:g} ms: {'met' if results['meets_target'] else 'NOT met'}"),
        ("tick p50 / p99, none", f"{base['tick_p50_ms']:.3f} / {base['tick_p99_ms']:.3f} ms",
         f"ratio {fig['p50_ratio']:.2f} / {fig['p99_ratio']:.2f}"),
        ("tick p50 / p99, none, unpaced", f"{hot['tick_p50_ms']:.3f} / {hot['tick_p99_ms']:.3f} ms",
         f"paced / unpaced p99 {base['tick_p99_ms'] / hot['tick_p99_ms']:.2f}"),
        ("one Tecm.step", f"{step_us:.1f} us",
         f"p99 with subscribers = {fig['p99_in_tecm_steps']:.0f} steps"),
        ("one Tecm.step, paced", f"{paced_step_us:.1f} us",
         f"after {1e3 / args.speed:g} ms idle, as each tick: p99 = {fig['p99_in_paced_tecm_steps']:.1f} steps"),
    ]  # fmt: skip
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
