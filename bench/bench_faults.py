"""`kill -9` at twenty random moments of a replay, restarted by a supervisor loop.

    python bench/bench_faults.py [--kills 20] [--speed 10] [--out bench/results/faults.json]

The long form of tests/test_service_kill.py (the same harness and checks,
tests/kill_harness.py): the bundled drive played into a FIFO at `--speed` times its pace
as a bus would carry it (lines nobody reads are lost), `packtherm run --log FIFO` saving
its state every tick, killed `--kills` times after a random 0.3-2 s of publishing and
started again each time, a depot subscriber recording every estimate and forecast across
all its lives. Asserted, and written with the figures: every restart resumed the last
tick's state or the one before (SOC and temperature within one tick's change of the
state at the kill), never a fresh start; no duplicate forecast stamp; one hole in the
forecasts per kill, each within its downtime; the last life ran to the end, exit 0.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from kill_harness import analyse, problems, read_log_lines, reference_estimates, supervise  # noqa: E402
from report import arguments, report  # noqa: E402
from service_helpers import BUNDLED_LOG  # noqa: E402


def main() -> int:
    ap = arguments(__doc__, "faults.json")
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=28)
    args = ap.parse_args()
    lines = read_log_lines(BUNDLED_LOG, 0.0, 1e9)
    with tempfile.TemporaryDirectory() as tmp:
        result = supervise(lines, Path(tmp), kills=args.kills, speed=args.speed,
                           seed=args.seed, alive_s=(0.3, 2.0))  # fmt: skip
        got = analyse(result, reference_estimates(lines, Path(tmp)))
    found = problems(got, args.kills)
    resumed = [r for r in got["resumes"] if r["resumed"]]
    temp_lost = [r["temp_lost_k"] for r in resumed if "temp_lost_k" in r]
    soc_lost = [r["soc_lost_pct"] for r in resumed if "soc_lost_pct" in r]
    fig = {
        "kills": got["kills"],
        "lives": got["lives"],
        "resumed": len(resumed),
        "restarts": len(got["resumes"]),
        "forecasts": got["forecasts"],
        "duplicate_forecast_stamps": got["duplicate_forecast_stamps"],
        "missed_counted": got["missed_counted"],
        "holes": got["holes"],
        "holes_outside_downtime": len(got["holes_outside_downtime"]),
        "downtime_log_s": got["downtime_log_s"],
        "lines_dropped": got["lines_dropped"],
        "ticks_lost_at_a_kill_max": max((r["last_tick"] - r["saved_tick"] for r in resumed), default=0),
        "temp_lost_k_max": max(temp_lost, default=0.0),
        "soc_lost_pct_max": max(soc_lost, default=0.0),
        "max_tick_temp_change_k": got["max_tick_temp_change_k"],
        "max_tick_soc_change_pct": got["max_tick_soc_change_pct"],
        "downtime_per_kill_log_s_median": got["downtime_log_s"] / max(got["kills"], 1),
        "hole_starts_behind_kill_s_median": statistics.median(got["hole_starts_behind_kill_s"] or [0.0]),
        "hole_ends_past_downtime_s_max": max(got["hole_ends_past_downtime_s"], default=0.0),
        "wall_s": got["wall_s"],
    }  # fmt: skip
    results = {
        "settings": {"kills": args.kills, "speed": args.speed, "seed": args.seed,
                     "log": BUNDLED_LOG.name, "log_lines": len(lines)},
        "figures": fig,
        "analysis": got,
        "problems": found,
        "lives_said": [life.stderr[-3:] for life in result.lives],
        "pass": {"contract": not found, "kills": got["kills"] == args.kills},
    }  # fmt: skip
    rows = [
        ("kill -9", f"{got['kills']}", f"{got['lives']} lives, {got['wall_s']:.0f} s at {args.speed:g}x"),
        ("restarts that resumed", f"{len(resumed)} of {len(got['resumes'])}",
         f"at most {fig['ticks_lost_at_a_kill_max']} tick behind the last published"),
        ("temperature lost at a kill, max", f"{fig['temp_lost_k_max'] * 1e3:.2f} mK",
         f"a tick's change at most {got['max_tick_temp_change_k'] * 1e3:.2f} mK"),
        ("SOC lost at a kill, max", f"{fig['soc_lost_pct_max']:.4f} %",
         f"a tick's change at most {got['max_tick_soc_change_pct']:.4f} %"),
        ("forecasts received", f"{got['forecasts']:,}",
         f"{got['duplicate_forecast_stamps']} duplicate stamps; {got['missed_counted']} samples counted missed"),
        ("holes", f"{got['holes']}", f"{fig['holes_outside_downtime']} outside a downtime"),
        ("hole end past its downtime, max", f"{fig['hole_ends_past_downtime_s_max']:.0f} s",
         "log time; a restart's first forecast the subscriber got"),
        ("downtime (log time)", f"{got['downtime_log_s']:.0f} s", f"{got['lines_dropped']:,} lines nobody read"),
        ("problems", f"{len(found)}", "; ".join(found)[:200]),
    ]  # fmt: skip
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
