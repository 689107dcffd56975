"""Soak: a simulated day through the whole service, unpaced.

    python bench/bench_soak.py [--hours 24] [--cache ~/.cache/packtherm/soak] [--out bench/results/soak.json]

The day (bench/soak_day.py: bus routes end to end, drivers A-D in turn, 15-45 degC over
the day, a charge at each terminus, the pack cooled towards ambient) as a candump log,
replayed by `packtherm run --log DAY --speed 0` in a fresh process as deployed (no mf4
extra), publishing on a Zenoh peer on loopback; a subscriber process records every health
payload (each minute of log time: the tick, its stamp, what was published, the process's
resident memory, the estimator's resets, the CAN counters).

Asserted, and written with the figures: exit 0; no drift of the tick schedule (tick k is
stamped first + k - 1 s, at every health payload); every tick published (estimates =
ticks at every health payload); resident memory growth <= 5 MB from hour 1 to the last
hour; every frame accounted for. Reported: estimator resets, CPU time, simulated s per s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bench_service import as_deployed  # noqa: E402
from report import arguments, report  # noqa: E402
from service_helpers import Lines, free_port  # noqa: E402
from soak_day import COOLING_W_PER_K, day_log  # noqa: E402

TARGETS = {"rss_growth_mb": 5.0, "drift": 0, "unpublished_ticks": 0}
HEALTH_SUBSCRIBER = r"""
import json, sys, time, zenoh
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("connect/retry", '{"period_init_ms": 100, "period_max_ms": 300}')
def on(s):
    sys.stdout.write(s.payload.to_string() + "\n")
    sys.stdout.flush()
with zenoh.open(conf) as session:
    sub = session.declare_subscriber("vehicle/*/bms/thermal/health", on)
    print(json.dumps({"ready": 1}), flush=True)
    time.sleep(1e6)
"""


def soak(log: Path, work: Path) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sub = subprocess.Popen([sys.executable, "-c", HEALTH_SUBSCRIBER, endpoint],
                           stdout=subprocess.PIPE, text=True)  # fmt: skip
    heard = Lines(sub.stdout)
    heard.wait_for("ready", 60.0)
    env = {**as_deployed(work), "PACKTHERM_PACK_COOLING_W_PER_K": str(COOLING_W_PER_K),
           "PACKTHERM_HEALTH_EVERY_S": "60"}  # fmt: skip
    cmd = [sys.executable, "-m", "packtherm.service.cli", "run", "--log", str(log), "--speed",
           "0", "--no-state", "--listen", endpoint]  # fmt: skip
    t0 = time.monotonic()
    run = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
    said = Lines(run.stderr)
    _, status, usage = os.wait4(run.pid, 0)
    wall = time.monotonic() - t0
    heard.quiet(2.0, 30.0)
    sub.kill()
    sub.wait()
    health = [json.loads(x) for x in heard.lines if x.startswith("{") and '"schema"' in x]
    return {"exit": os.waitstatus_to_exitcode(status), "wall_s": wall,
            "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024,
            "health": health, "stderr": said.lines[-3:]}  # fmt: skip


def figures(run: dict, day: dict) -> dict:
    health = run["health"]
    first = health[0]
    t0 = first["timestamp_unix_s"] - (first["tick"] - 1)
    drift = [h["tick"] for h in health if abs(h["timestamp_unix_s"] - (t0 + h["tick"] - 1)) > 1e-3]
    unpublished = [h["tick"] for h in health
                   if h["published"].get("estimate") != h["ticks"] - h["gap_ticks"]]  # fmt: skip
    hour1 = next(h for h in health if h["tick"] >= 3600)
    last = health[-1]
    c = last["can"]
    return {
        "simulated_h": last["tick"] / 3600.0,
        "ticks": last["ticks"],
        "health_payloads": len(health),
        "drift": len(drift),
        "unpublished_ticks": len(unpublished),
        "rss_hour1_mb": hour1["rss_mb"],
        "rss_last_mb": last["rss_mb"],
        "rss_growth_mb": last["rss_mb"] - hour1["rss_mb"],
        "rss_max_mb": max(h["rss_mb"] for h in health),
        "estimator_resets": last["estimator"]["resets"],
        "forecasts_published": last["published"].get("forecast", 0),
        "frames_seen": c["frames_seen"],
        "frames_accounted": c["frames_seen"] == c["frames_used"] + sum(c["rejected"].values()),
        "frames_in_log": day["frames"],
        "tick_overruns": last["tick_overruns"],
        "clock_steps": last["clock_steps"]["steps"],
        "sim_s_per_s": last["tick"] / run["wall_s"],
        "cpu_share": run["cpu_s"] / run["wall_s"],
    }


def main() -> int:
    ap = arguments(__doc__, "soak.json")
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "packtherm" / "soak")
    args = ap.parse_args()
    t = time.monotonic()
    log, day = day_log(args.cache, args.hours)
    made_s = time.monotonic() - t
    with tempfile.TemporaryDirectory() as tmp:
        run = soak(log, Path(tmp))
    if run["exit"] != 0 or not run["health"]:
        print(f"the service failed: exit {run['exit']}: {run['stderr']}", file=sys.stderr)
        return 1
    fig = figures(run, day)
    fig["frames_accounted_all"] = fig["frames_seen"] == day["frames"]
    results = {
        "hours_asked": args.hours,
        "day": {**day, "made_s": made_s},
        "run": {k: run[k] for k in ("exit", "wall_s", "cpu_s", "peak_rss_mb", "stderr")},
        "figures": fig,
        "targets": TARGETS,
        "pass": {
            "rss_growth_mb": fig["rss_growth_mb"] <= TARGETS["rss_growth_mb"],
            "drift": fig["drift"] == 0,
            "unpublished_ticks": fig["unpublished_ticks"] == 0,
            "exit": run["exit"] == 0,
            "frames_accounted": fig["frames_accounted"] and fig["frames_accounted_all"],
        },
    }
    rows = [
        ("simulated", f"{fig['simulated_h']:.1f} h",
         f"{fig['ticks']:,} ticks, {day['frames']:,} frames (a day of {args.hours:g} h asked)"),
        ("wall time, unpaced", f"{run['wall_s']:.0f} s", f"{fig['sim_s_per_s']:,.0f} simulated s per s"),
        ("tick schedule drift", f"{fig['drift']}", f"of {fig['health_payloads']} health payloads checked"),
        ("ticks not published", f"{fig['unpublished_ticks']}", "estimates = ticks at every health payload"),
        ("RSS hour 1 -> last", f"{fig['rss_hour1_mb']:.1f} -> {fig['rss_last_mb']:.1f} MB",
         f"growth {fig['rss_growth_mb']:+.2f} MB; target <= {TARGETS['rss_growth_mb']:g}"),
        ("estimator resets", f"{fig['estimator_resets']}", f"{fig['estimator_resets'] / fig['simulated_h']:.2f} per hour"),
        ("frames seen", f"{fig['frames_seen']:,}", "= used + rejected" if fig["frames_accounted"] else "NOT accounted"),
        ("CPU", f"{run['cpu_s']:.0f} s", f"{100 * fig['cpu_share']:.0f} % of a core while unpaced"),
    ]  # fmt: skip
    return report(results, rows, args.out)


if __name__ == "__main__":
    sys.exit(main())
