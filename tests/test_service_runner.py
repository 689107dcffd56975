"""The onboard service's loop in process: payloads and their schemas, log time, stale
signals, gaps, state saved and resumed, the systemd watchdog (a bus that goes away:
test_service_live_faults.py)."""

from __future__ import annotations

import contextlib
import json
import logging
import re
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from service_helpers import CELL_TEMP_ID, check_payload, cut_log

from packtherm.deploy import bundled
from packtherm.service.onboard import state_store
from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner
from packtherm.service.onboard.sd_notify import Notifier


class ListSink:
    def __init__(self) -> None:
        self.got: list[tuple[str, dict]] = []

    def put(self, kind: str, payload: dict) -> bool:
        json.dumps(payload, allow_nan=False)  # valid JSON: no NaN slipped past the builders
        self.got.append((kind, payload))
        return True

    def of(self, kind: str) -> list[dict]:
        return [p for k, p in self.got if k == kind]


def make_config(tmp_path: Path, **overrides):
    return load_config(overrides={"state.dir": str(tmp_path / "state"), **overrides})


@pytest.fixture(scope="module")
def short_log(tmp_path_factory) -> Path:
    return cut_log(tmp_path_factory.mktemp("logs") / "short.log", 0.0, 180.0)


def run_log(config, log: Path, sink=None, **kw) -> tuple[Runner, ListSink]:
    sink = sink or ListSink()
    runner = Runner(config, sink, log_path=log, speed=0, **kw)
    runner.run()
    return runner, sink


def test_every_payload_follows_its_schema_and_ticks_in_log_time(tmp_path, short_log):
    runner, sink = run_log(make_config(tmp_path), short_log, save_state=False)
    forecasts = sink.of("forecast")
    assert len(forecasts) >= 175 and runner.stats.ticks == len(sink.of("estimate"))
    for kind in ("estimate", "forecast", "precool", "health"):
        assert sink.of(kind), kind
        for payload in sink.of(kind)[:: max(1, len(sink.of(kind)) // 20)]:
            check_payload(kind, payload)
    stamps = np.array([f["timestamp_unix_s"] for f in forecasts])
    assert np.allclose(np.diff(stamps), 1.0)  # 1 Hz of the log's own clock
    assert stamps[0] == pytest.approx(1.7e9 + 1, abs=1.0)  # the log starts at 1.7e9
    f = forecasts[-1]
    assert [s["scenario"] for s in f["scenarios"]] == ["heat-average", "recent"]
    assert all(len(s["temps_c"]) == 120 and s["model"] == "narx-heat" for s in f["scenarios"])
    health = sink.of("health")[-1]
    assert health["can"]["frames_seen"] > 0 and health["stale_inputs"] == []
    assert health["missing_inputs"] == {} and health["files"]["model"]["sha256"]


def test_a_stale_signal_is_reported_and_the_service_keeps_publishing(tmp_path):
    log = cut_log(tmp_path / "no-temp.log", 0.0, 150.0,
                  drop=lambda t, m: m.arbitration_id == CELL_TEMP_ID and 60 <= t < 120)  # fmt: skip
    stale_seen = []

    def sink_put(kind, payload):
        if kind == "health":
            stale_seen.append((payload["tick"], payload["stale_inputs"]))
        return True

    sink = ListSink()
    sink.put = lambda k, p: (ListSink.put(sink, k, p), sink_put(k, p))[0]
    run_log(make_config(tmp_path, **{"health.every_s": 1}), log, sink, save_state=False)
    during = [s for t, s in stale_seen if 65 <= t < 118]
    after = [s for t, s in stale_seen if t > 125]
    assert during and all(s == ["temp_c"] for s in during)
    assert after and all(s == [] for s in after)
    assert len(sink.of("forecast")) >= 145  # published throughout
    est = [p for p in sink.of("estimate") if 65 <= p["tick"] < 118]
    assert all(p["temp_sensor_c"] is None for p in est)
    assert max(p["input_ages_s"]["temp_sensor_c"] for p in est) >= 50


def test_a_silent_gap_is_ticked_through_without_a_burst(tmp_path):
    log = cut_log(tmp_path / "gap.log", 0.0, 120.0, drop=lambda t, m: 40 <= t < 60)
    runner, sink = run_log(make_config(tmp_path), log, save_state=False)
    ticks = [p["tick"] for p in sink.of("estimate")]
    assert runner.stats.gap_ticks >= 15  # the silent seconds were ticked (estimator predicts)
    assert ticks == sorted(ticks) and len(ticks) == len(set(ticks))
    assert len(ticks) < runner.stats.ticks  # ... but not each published: no burst


def test_state_is_saved_and_resumed_and_continues_the_estimate(tmp_path):
    first = cut_log(tmp_path / "a.log", 0.0, 100.0)
    second = cut_log(tmp_path / "b.log", 100.0, 200.0)
    config = make_config(tmp_path, **{"state.max_age_s": 1e12})
    r1, s1 = run_log(config, first)
    saved = json.loads(r1.state_path.read_text())
    assert saved["schema"] == state_store.SCHEMA and saved["pipeline"]["tick"] == r1.stats.ticks
    r2 = Runner(config, ListSink(), log_path=second, speed=0)
    assert r2.resume().startswith("found, saved at tick")
    r2.run()
    assert r2.state.resume.reason.startswith("resumed (saved 1 s before the first tick")
    e1 = s1.of("estimate")[-1]
    e2 = r2.sink.of("estimate")[0]
    assert e2["tick"] == e1["tick"] + 1 + r2.stats.gap_ticks  # the tick count goes on
    assert e2["timestamp_unix_s"] == e1["timestamp_unix_s"] + 1  # and the 1 Hz grid
    assert abs(e2["temp_c"] - e1["temp_c"]) < 0.02 and e2["initialised"]


def test_a_corrupt_state_file_is_reported_and_ignored(tmp_path, short_log):
    config = make_config(tmp_path)
    path = config.state_dir / "bus-001.json"
    path.parent.mkdir(parents=True)
    path.write_text('{"schema": "packtherm.service-state/2", "pipel')
    runner = Runner(config, ListSink(), log_path=short_log, speed=0)
    assert runner.resume().startswith("corrupt")
    runner.run()
    assert runner.sink.of("forecast") and json.loads(path.read_text())["pipeline"]
    assert (path.parent / "bus-001.json.corrupt").exists()
    health = runner.sink.of("health")[-1]
    assert health["state"]["resumed"].startswith("corrupt")


def test_watchdog_ready_then_one_per_tick_and_silent_while_the_loop_stalls(tmp_path, short_log):
    path = tmp_path / "notify"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(0.05)
    got: list[tuple[float, bytes]] = []

    class StallingSink(ListSink):
        def put(self, kind, payload):
            if kind == "estimate" and payload["tick"] == 30:
                time.sleep(1.5)  # the loop stalls here
            return super().put(kind, payload)

    runner = Runner(make_config(tmp_path), StallingSink(), log_path=short_log, speed=20,
                    notifier=Notifier(str(path)), save_state=False)  # fmt: skip
    thread = threading.Thread(target=runner.run)
    thread.start()
    while thread.is_alive():
        with contextlib.suppress(TimeoutError):
            got.append((time.monotonic(), sock.recv(100)))
    thread.join()
    while True:  # what arrived while the loop finished
        try:
            got.append((time.monotonic(), sock.recv(100)))
        except TimeoutError:
            break
    sock.close()
    messages = [m for _, m in got]
    assert messages[0].startswith(b"READY=1") and messages.count(b"READY=1") == 0
    watchdogs = [t for t, m in got if m == b"WATCHDOG=1"]
    assert len(watchdogs) >= runner.stats.ticks - 2  # one per (initialised) tick
    gaps = np.diff(watchdogs)
    assert gaps.max() > 1.3  # none while the loop stalled
    assert np.median(gaps) < 0.1  # at 20x, a tick every 50 ms
    assert messages[-1] == b"STOPPING=1"


def test_running_off_the_cells_grid_is_counted_in_health_logged_once_and_resumed(
    tmp_path, short_log, caplog
):
    """A cell identified at 40-70 degC, run at the log's 25 degC: the TECM runs on the
    grid's edge, and the service says so (health, one log line) and remembers it."""
    text = bundled("cells/lfp-20ah.yaml").read_text()
    grid = re.search(r"^grid:\n(?:  .*\n)+", text, re.M).group(0)
    (axis,) = re.findall(r"^  temp_c: \[(.*)\]$", grid, re.M)
    hot = ", ".join(str(float(x) + 25.0) for x in axis.split(","))
    cell = tmp_path / "hot-cell.yaml"
    cell.write_text(text.replace(grid, grid.replace(f"[{axis}]", f"[{hot}]")))
    config = make_config(tmp_path, cell=str(cell), **{"state.max_age_s": 1e12})
    with caplog.at_level(logging.WARNING, logger="packtherm"):
        runner, sink = run_log(config, short_log)
    grid_health = sink.of("health")[-1]["grid_excursions"]
    check_payload("health", sink.of("health")[-1])
    assert grid_health["temp_c"]["grid"][0] == pytest.approx(40.0)
    below = grid_health["temp_c"]["below"]
    assert grid_health["samples_outside"] == grid_health["samples"] == below["samples"] > 100
    assert 14.0 < below["max"] < 16.0  # the log is at ~25 degC
    said = [r.getMessage() for r in caplog.records if "parameter grid" in r.getMessage()]
    assert len(said) == 1 and "below the grid's 40 °C" in said[0]
    later = cut_log(short_log.with_name("later.log"), 180.0, 190.0)
    resumed = Runner(config, ListSink(), log_path=later, speed=0)
    resumed.resume()
    resumed.run()
    assert resumed.state.resume.reason.startswith("resumed")
    first = runner.pipeline.excursions.to_dict()
    after = resumed.health()["grid_excursions"]
    assert (
        after["samples"] > first["samples"] and after["temp_c"]["grid"] == first["temp_c"]["grid"]
    )
    assert after["temp_c"]["below"]["samples"] > below["samples"]  # counted on from the saved


def test_on_the_grid_nothing_is_counted(tmp_path, short_log):
    _, sink = run_log(make_config(tmp_path), short_log, save_state=False)
    grid_health = sink.of("health")[-1]["grid_excursions"]
    assert grid_health["samples"] > 100 and grid_health["samples_outside"] == 0
