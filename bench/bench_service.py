"""The onboard service's cost: tick latency, replay throughput, memory, time to first publish.

    python bench/bench_service.py [--hours 1] [--out bench/results/service.json]

1. Tick latency: the bundled log replayed as fast as possible (`--speed 0`) through the
   whole pipeline with the default config's two scenarios, the payloads built and put on
   a real Zenoh peer on loopback; per tick the time from the sample to the last put
   (p50/p99), beside one `Tecm.step` measured in the same run (the ratio is what the
   machine's load does not change).
2. Replay throughput: simulated seconds per wall second of that run.
3. Resident memory after one simulated hour: `packtherm run --log` on the bundled log
   repeated to an hour (timestamps shifted), in a fresh process; its peak RSS, beside a
   bare interpreter that imports the same packages.
4. Start to first publish: a subscriber waits; `packtherm run --log` starts; the time from
   the process start to the subscriber's first forecast, beside `python -c pass`.
3 and 4 run as deployed (`as_deployed`: without the optional mf4 extra, which python-can
would otherwise import with `can`).

Targets: p99 tick <= 2 ms, >= 1,000 simulated s per s, RSS <= 150 MB, first publish <= 3 s.
Writes JSON and prints a table (medians over `--repeat` runs where it says so).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from service_helpers import BUNDLED_LOG, free_port, start_subscriber  # noqa: E402

from packtherm.deploy import DEFAULT_CELL, bundled  # noqa: E402
from packtherm.drivers.cell_file import load_cell_parameters  # noqa: E402
from packtherm.drivers.zenoh_publisher import ZenohPublisher  # noqa: E402
from packtherm.drivers.zenoh_session import ZenohSettings  # noqa: E402
from packtherm.models.cell.tecm import PackLayout, Tecm  # noqa: E402
from packtherm.service.onboard.config import load_config  # noqa: E402
from packtherm.service.onboard.runner import Runner  # noqa: E402

TARGETS = {"tick_p99_ms": 2.0, "sim_s_per_s": 1000.0, "rss_mb": 150.0, "first_publish_s": 3.0}
RSS_SCRIPT = """
import resource, subprocess, sys
proc = subprocess.run(sys.argv[1:], capture_output=True, text=True)
usage = resource.getrusage(resource.RUSAGE_CHILDREN)
print(proc.returncode, usage.ru_maxrss, proc.stderr.strip().splitlines()[-1] if proc.stderr else "")
"""


def tecm_step_us(n: int = 3000, gap_s: float = 0.0) -> float:
    """Median time of one `Tecm.step_pack` (us): the machine's yardstick.

    `gap_s` > 0 sleeps that long before each step, as a paced replay's ticks do: the step
    then runs cold (on this project's VM, 50 ms of idle make it ~13x slower), which is
    the yardstick of a paced tick."""
    tecm = Tecm(load_cell_parameters(bundled(DEFAULT_CELL)), PackLayout(160, 20))
    state = tecm.rest_state(0.6, 25.0)
    times = []
    for k in range(n):
        if gap_s:
            time.sleep(gap_s)
        t0 = time.perf_counter()
        state = tecm.step_pack(state, 200.0 * np.sin(k / 7.0), 1.0, 298.15).state
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def tick_latency(repeat: int) -> dict:
    runs = []
    for _ in range(repeat):
        port = free_port()
        config = load_config(env={})
        from dataclasses import replace

        config = replace(config, zenoh=ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)))
        with ZenohPublisher(config.zenoh, config.vehicle_id) as pub:
            runner = Runner(config, pub, log_path=BUNDLED_LOG, speed=0, save_state=False,
                            keep_tick_times=True)  # fmt: skip
            t0 = time.perf_counter()
            runner.run()
            wall = time.perf_counter() - t0
        total = np.array(runner.stats.tick_total_s) * 1e3
        runs.append({
            "ticks": runner.stats.ticks,
            "wall_s": wall,
            "tick_p50_ms": float(np.percentile(total, 50)),
            "tick_p99_ms": float(np.percentile(total, 99)),
            "pipeline_p50_ms": float(np.median(runner.stats.tick_compute_s) * 1e3),
            "sim_s_per_s": runner.stats.ticks / wall,
        })  # fmt: skip
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]} | {"runs": runs}


def hour_log(out: Path, hours: float) -> float:
    """The bundled log repeated (timestamps shifted) to `hours`; its length in s."""
    frames = list(can.LogReader(str(BUNDLED_LOG)))
    span = frames[-1].timestamp - frames[0].timestamp + 1.0
    copies = int(np.ceil(hours * 3600 / span))
    with can.Logger(str(out)) as logger:
        for c in range(copies):
            for m in frames:
                m2 = can.Message(timestamp=m.timestamp + c * span, arbitration_id=m.arbitration_id,
                                 is_extended_id=m.is_extended_id, data=m.data, channel=m.channel)  # fmt: skip
                logger.on_message_received(m2)
    return copies * span


def as_deployed(work: Path) -> dict[str, str]:
    """Environment of a gateway install (`pip install packtherm`, no extras): asammdf, which
    the dev/test install brings with the mf4 extra and python-can imports with `can`
    (pandas with it, ~75 MB), is made unimportable, as python-can expects it may be."""
    shim = work / "as-deployed"
    shim.mkdir(exist_ok=True)
    (shim / "asammdf.py").write_text('raise ImportError("not part of a gateway install")\n')
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(shim), os.environ.get("PYTHONPATH")])),
    }


def resident_memory(hours: float, work: Path) -> dict:
    log = work / "hour.log"
    seconds = hour_log(log, hours)
    cmd = [sys.executable, "-m", "packtherm.service.cli", "run", "--log", str(log), "--speed", "0",
           "--no-state", "--listen", f"tcp/127.0.0.1:{free_port()}"]  # fmt: skip
    env = as_deployed(work)
    out = subprocess.run([sys.executable, "-c", RSS_SCRIPT, *cmd], capture_output=True, text=True,
                         env=env)  # fmt: skip
    rc, kb, last = out.stdout.split(" ", 2)
    assert rc == "0", out.stdout + out.stderr
    bare = subprocess.run(
        [sys.executable, "-c", RSS_SCRIPT, sys.executable, "-c",
         "import numpy, scipy, zenoh, can, cantools, filterpy, packtherm.service.onboard.runner"],
        capture_output=True, text=True, env=env,
    )  # fmt: skip
    return {
        "simulated_s": seconds,
        "rss_mb": int(kb) / 1024,
        "imports_only_rss_mb": int(bare.stdout.split(" ")[1]) / 1024,
        "summary": last.strip(),
    }


def first_publish(repeat: int, work: Path) -> dict:
    times, baseline = [], []
    for _ in range(repeat):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        sub = start_subscriber(endpoint, "vehicle/bus-001/bms/thermal/forecast", 12.0)
        while sub.stdout.readline().find("ready") < 0:
            pass
        t_ref = time.monotonic()
        run = subprocess.Popen(
            [sys.executable, "-m", "packtherm.service.cli", "run", "--log", str(BUNDLED_LOG),
             "--speed", "1", "--no-state", "--listen", endpoint],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=as_deployed(work),
        )  # fmt: skip
        line = sub.stdout.readline()
        got = time.monotonic() - t_ref
        run.terminate()
        run.wait(timeout=10)
        sub.kill()
        sub.wait()
        if "payload" in line:
            times.append(got)
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        baseline.append(time.monotonic() - t0)
    return {
        "first_publish_s": statistics.median(times) if times else float("nan"),
        "python_startup_s": statistics.median(baseline),
        "runs_s": times,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "service.json")
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        step_us = tecm_step_us()
        tick = tick_latency(args.repeat)
        memory = resident_memory(args.hours, work)
        start = first_publish(args.repeat, work)
    results = {
        "tecm_step_us": step_us,
        "tick": tick,
        "memory": memory,
        "start": start,
        "targets": TARGETS,
        "machine": {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]},
    }
    results["pass"] = {
        "tick_p99_ms": tick["tick_p99_ms"] <= TARGETS["tick_p99_ms"],
        "sim_s_per_s": tick["sim_s_per_s"] >= TARGETS["sim_s_per_s"],
        "rss_mb": memory["rss_mb"] <= TARGETS["rss_mb"],
        "first_publish_s": start["first_publish_s"] <= TARGETS["first_publish_s"],
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    rows = [
        ("tick p50 (whole tick, 2 scenarios, Zenoh put)", f"{tick['tick_p50_ms']:.3f} ms",
         f"{tick['tick_p50_ms'] * 1e3 / step_us:.0f}x one Tecm.step ({step_us:.1f} us)"),
        ("tick p99", f"{tick['tick_p99_ms']:.3f} ms", f"target <= {TARGETS['tick_p99_ms']} ms"),
        ("pipeline only, p50", f"{tick['pipeline_p50_ms']:.3f} ms", ""),
        ("replay throughput (--speed 0)", f"{tick['sim_s_per_s']:.0f} sim s/s",
         f"target >= {TARGETS['sim_s_per_s']:.0f}"),
        (f"RSS after {memory['simulated_s'] / 3600:.1f} simulated h", f"{memory['rss_mb']:.0f} MB",
         f"imports alone {memory['imports_only_rss_mb']:.0f} MB; target <= {TARGETS['rss_mb']:.0f}"),
        ("start to first publish", f"{start['first_publish_s']:.2f} s",
         f"python -c pass {start['python_startup_s']:.2f} s; target <= {TARGETS['first_publish_s']}"),
    ]  # fmt: skip
    width = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:>14}  {note}")
    print(f"wrote {args.out}")
    return 0 if all(results["pass"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
