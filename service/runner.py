"""The onboard service's loop: CAN in, one pipeline tick per second, payloads out.

Two clocks:

- a live bus: a reader thread decodes frames into the 1 Hz sampler; the main thread
  ticks on the monotonic clock (no drift: tick k is due at start + k s), closes the
  sampler's window up to the frames' clock minus a small latency margin, and runs the
  pipeline. A silent bus still ticks (every input stale: the estimator predicts).
- the frames' own clock: a log (`--log FILE --speed X`, replayed X times faster than it
  was recorded, 0 as fast as possible) or a bus that carries a replay with its recorded
  timestamps (the demo); each sampler window is a tick, and the run ends with the frames
  (the end of the log, or a replay that went quiet).

A gap of seconds without any sample (a silent bus in a log) is ticked through second by
second without forecasts, so the estimator's state and the input history stay on the
1 Hz grid; only the latest tick publishes, so a late loop catches up without a burst. A
tick that starts later than it was due is counted as an overrun. The estimator's state
and the input history are saved every `state.save_every_s` and on shutdown; SIGTERM or
SIGINT finish the tick, save, close the bus and the Zenoh session and return 0.
"""

from __future__ import annotations

import hashlib
import logging
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from packtherm.drivers.can_decode import Decoder, load_dbc
from packtherm.drivers.can_source import BusSource, LogSource
from packtherm.drivers.signal_map import INPUTS, check_against_dbc
from packtherm.models.cell.params import load_cell_parameters
from packtherm.models.forecast import load_model

from . import payloads, state_store
from .config import ServiceConfig
from .pipeline import Pipeline, TickResult
from .sampler import Sample, Sampler
from .sd_notify import Notifier

log = logging.getLogger("packtherm.service")

LATENCY_MARGIN_S = 0.15  # a live window closes this long after its end (frame latency)
MAX_TICKED_GAP_S = 600  # a longer gap is one tick of its length, not one per second
STATE_FILE = "state.json"


class Sink(Protocol):
    """Where payloads go (the Zenoh publisher, or a list in tests)."""

    def put(self, kind: str, payload: dict[str, Any]) -> bool: ...


@dataclass
class RunStats:
    ticks: int = 0
    published: dict[str, int] = field(default_factory=dict)
    overruns: int = 0
    gap_ticks: int = 0
    saves: int = 0
    save_failures: int = 0
    resumed: str = ""
    tick_compute_s: list[float] = field(default_factory=list)  # pipeline only
    tick_total_s: list[float] = field(default_factory=list)  # pipeline, payloads, publishing


class Runner:
    """Runs the service until the log ends or `stop()` is called."""

    def __init__(
        self,
        config: ServiceConfig,
        sink: Sink,
        *,
        log_path: str | Path | None = None,
        speed: float = 1.0,
        frame_source: Any = None,
        notifier: Notifier | None = None,
        on_tick: Callable[[TickResult], None] | None = None,
        bus_factory: Callable[..., Any] | None = None,
        save_state: bool = True,
        keep_tick_times: bool = False,
    ) -> None:
        self.config = config
        self.sink = sink
        self.log_path = Path(log_path) if log_path is not None else None
        self.speed = speed
        self.frame_source = frame_source  # a CanSource ticked on its frames' clock
        self.notifier = notifier or Notifier()
        self.on_tick = on_tick
        self.bus_factory = bus_factory
        self.save_state = save_state
        self.keep_tick_times = keep_tick_times
        self.stats = RunStats()
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._source: Any = None
        self._last_save = -math.inf
        self._ready = False
        self._grid_said = False  # the first excursion beyond the cell's grid is logged once
        self.cell_sha256 = _sha256(config.cell_path)
        self.model_sha256 = _sha256(config.model_path)
        cell = load_cell_parameters(config.cell_path)
        self.pipeline = Pipeline(config, cell, load_model(config.model_path))
        self.db = load_dbc(config.can.dbc_path)
        check_against_dbc(config.can.signals, self.db, config.source, config.can.dbc_path.name)
        self._samples: list[Sample] = []
        self.sampler = Sampler(config.can.signals, config.can.stale_after_s, self._on_sample)
        self.decoder = Decoder(
            self.db, config.can.signals, self.sampler.add, on_timeline_reset=self.sampler.shift
        )
        self._lock = threading.Lock()
        self._tick_on_sample = False
        self._last_k: int | None = None
        self._valid: dict[str, bool] = {}  # the latest sample's valid flags

    # ------------------------------------------------------------------ control

    def stop(self) -> None:
        """Ask the loop to finish its tick and return (thread- and signal-safe)."""
        self._stop.set()
        if self._source is not None and self._frames_clock:
            self._source.close()

    @property
    def _frames_clock(self) -> bool:
        return self.log_path is not None or self.frame_source is not None

    @property
    def state_path(self) -> Path:
        return self.config.state_dir / STATE_FILE

    def resume(self) -> str:
        """Resume a fresh saved state if there is one; the reason either way."""
        loaded = state_store.load(
            self.state_path, self.config.vehicle_id, self.config.state_max_age_s
        )
        reason = loaded.reason
        if loaded.state is not None:
            if (
                loaded.state.get("cell_sha256") != self.cell_sha256
                or loaded.state.get("model_sha256") != self.model_sha256
            ):
                reason = "saved for another cell or model file"
            else:
                try:
                    self.pipeline.restore(loaded.state["pipeline"])
                except (KeyError, ValueError, TypeError) as exc:
                    reason = f"corrupt ({type(exc).__name__}: {exc})"
        self.stats.resumed = reason
        return reason

    def run(self) -> int:
        """The loop (module docstring); returns the exit status (0)."""
        try:
            if self._frames_clock:
                self._run_frames()
            else:
                self._run_live()
        finally:
            self._save(force=True)
            self.notifier.stopping()
        return 0

    # ------------------------------------------------------------------ log time

    def _run_frames(self) -> None:
        if self.frame_source is not None:
            self._source = self.frame_source
        else:
            self._source = LogSource(self.log_path, speed=None if self.speed == 0 else self.speed)
        self._tick_on_sample = True  # each closed window is a tick, inside the decoder's loop
        with self._source as source:
            self.decoder.run(source)  # ends with the frames, or when stop() closes the source
            if not self._stop.is_set():
                self.sampler.flush()

    def _on_sample(self, sample: Sample) -> None:
        if self._tick_on_sample:
            self._process([sample])
        else:
            self._samples.append(sample)

    # ------------------------------------------------------------------ live bus

    def _run_live(self) -> None:
        can = self.config.can
        kwargs: dict[str, Any] = dict(can.bus_options)
        if self.bus_factory is not None:
            kwargs["bus_factory"] = self.bus_factory
        self._source = BusSource(
            can.interface, can.channel, can_filters=self.decoder.can_filters(), **kwargs
        )
        reader = threading.Thread(target=self._read_bus, name="can-reader", daemon=True)
        with self._source:
            reader.start()
            start = time.monotonic()
            k = 0
            while not self._stop.is_set():
                k += 1
                due = start + k
                if self._stop.wait(max(0.0, due - time.monotonic())):
                    break
                late = time.monotonic() - due
                if late > 0.5:  # the tick started half a second late or more
                    self.stats.overruns += 1
                    skip = int(late)  # catch up: the skipped seconds are ticked, not published
                    k += skip
                with self._lock:
                    if self.decoder.frames_seen:  # windows start at the first frame
                        self.sampler.advance(time.time() - LATENCY_MARGIN_S)
                    samples = self._drain()
                if not samples:
                    samples = [self._stale_sample()]
                self._process(samples)
        reader.join(timeout=1.0)

    def _read_bus(self) -> None:
        lock, feed = self._lock, self.decoder.feed
        for ts, msg in self._source:
            with lock:
                feed(ts, msg)
            if self._stop.is_set():
                return

    def _stale_sample(self) -> Sample:
        """A tick with no valid input (nothing came from the bus this second)."""
        return self._stale_at(-1)

    def _drain(self) -> list[Sample]:
        out = list(self._samples)
        self._samples.clear()
        return out

    # ------------------------------------------------------------------ ticks

    def _process(self, samples: list[Sample]) -> None:
        """Tick every sample (and the seconds a gap skipped), publish the latest, stamped
        with its time on the frames' clock (a log's own time in a replay)."""
        ticks: list[tuple[Sample, float]] = []
        for s in samples:
            # on the frames' clock a silent stretch comes as one sample after a gap; on
            # the wall clock the loop itself ticked through it
            gap = 1
            if self._last_k is not None and self._frames_clock and s.elapsed_s >= 0:
                gap = s.elapsed_s - self._last_k
            if gap > MAX_TICKED_GAP_S:
                ticks.append((s, float(gap)))
            else:
                for j in range(1, gap):
                    ticks.append((self._stale_at(self._last_k + j), 1.0))
                    self.stats.gap_ticks += 1
                ticks.append((s, 1.0))
            if s.elapsed_s >= 0:  # a synthesised stale tick is not on the frames' grid
                self._last_k = s.elapsed_s
            self._valid = dict(zip(INPUTS, s.valid.tolist(), strict=True))
        for n, (s, dt) in enumerate(ticks):
            last = n == len(ticks) - 1
            t0 = time.perf_counter()
            result = self.pipeline.tick(s, dt, forecast=last)
            self.stats.ticks += 1
            if self.keep_tick_times and last:
                self.stats.tick_compute_s.append(result.compute_s)
            if last:
                stamp = s.time_s if math.isfinite(s.time_s) else time.time()
                self._publish(result, stamp)
                if self.keep_tick_times:
                    self.stats.tick_total_s.append(time.perf_counter() - t0)
                if self.on_tick is not None:
                    self.on_tick(result)
        self._save()

    def _stale_at(self, k: int) -> Sample:
        n = len(INPUTS)
        return Sample(
            math.nan, k, np.full(n, math.nan), np.full(n, math.inf), np.zeros(n, bool), math.nan
        )

    def _publish(self, r: TickResult, now: float) -> None:
        vid, tick = self.config.vehicle_id, r.tick
        self._put("estimate", payloads.estimate_payload(vid, now, tick, r.estimate, r.inputs))
        if r.forecasts:
            self._put(
                "forecast",
                payloads.forecast_payload(vid, now, tick, r.estimate.temp_c, r.forecasts),
            )
        if r.advice is not None:
            self._put(
                "precool",
                payloads.precool_payload(
                    vid,
                    now,
                    tick,
                    r.advice,
                    self.config.advice_scenario,
                    self.pipeline.advisor.switches,
                ),
            )
        if tick == 1 or tick % int(self.config.health_every_s) == 0:
            self._put("health", payloads.health_payload(vid, now, tick, self.health()))
        if not self._grid_said and self.pipeline.excursions.outside:
            self._grid_said = True
            log.warning("vehicle %s: %s", vid, self.pipeline.excursions.summary())
        if r.estimate.initialised:
            if not self._ready:
                self._ready = True
                self.notifier.ready(f"first tick done, vehicle {vid}")
            self.notifier.watchdog()

    def _put(self, kind: str, payload: dict[str, Any]) -> None:
        if self.sink.put(kind, payload):
            self.stats.published[kind] = self.stats.published.get(kind, 0) + 1

    def _save(self, force: bool = False) -> None:
        if not self.save_state:
            return
        now = time.monotonic()
        if not force and now - self._last_save < self.config.save_every_s:
            return
        self._last_save = now
        state = {
            "cell_sha256": self.cell_sha256,
            "model_sha256": self.model_sha256,
            "pipeline": self.pipeline.state(),
        }
        try:
            state_store.save(self.state_path, state, self.config.vehicle_id)
            self.stats.saves += 1
        except (OSError, ValueError) as exc:
            self.stats.save_failures += 1
            if self.stats.save_failures == 1:
                log.warning("cannot save the state to %s (%s); going on", self.state_path, exc)

    # ------------------------------------------------------------------ health

    def health(self) -> dict[str, Any]:
        """Counters for the health payload (what was rejected, what is stale, and why)."""
        p = self.pipeline
        est = p.estimator.estimate
        source: dict[str, Any] = {}
        if isinstance(self._source, BusSource):
            source = {"bus_episodes": self._source.episodes, "bus_reconnects": self._source.reconnects,
                      "bus_connected": self._source.connected}  # fmt: skip
        elif isinstance(self._source, LogSource):
            source = {"unreadable_log_entries": self._source.unreadable}
        stale_now = [n for n in INPUTS if n in self.config.can.signals and not self._valid.get(n)]
        return {
            "uptime_s": round(time.monotonic() - self._started, 1),
            "ticks": self.stats.ticks,
            "tick_overruns": self.stats.overruns,
            "gap_ticks": self.stats.gap_ticks,
            "can": {**self.decoder.counters(), **source},
            "stale_inputs": stale_now,
            "stale_periods": dict(self.sampler.stale_periods),
            "stale_ticks": dict(p.counters.inputs_stale),
            "missing_inputs": self.config.missing_inputs(),
            "estimator": {
                "initialised": est.initialised,
                "resets": est.resets,
                "r_scale": payloads._num(est.r_scale, 5),
                "cooling_scale": payloads._num(est.cooling_scale, 5),
                "heat_scale": payloads._num(est.heat_scale, 5),
                "consistency": payloads.consistency(p.estimator.trust.summary()),
                "counters": dict(p.estimator.counters),
            },
            "forecast_errors": p.counters.forecast_errors,
            "precool_switches": p.advisor.switches,
            "grid_excursions": p.excursions.to_dict(),
            "published": dict(self.stats.published),
            "state": {
                "resumed": self.stats.resumed,
                "saves": self.stats.saves,
                "save_failures": self.stats.save_failures,
            },
            "files": {
                "cell": {"path": str(self.config.cell_path), "sha256": self.cell_sha256},
                "model": {"path": str(self.config.model_path), "sha256": self.model_sha256},
            },
        }


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def print_err(message: str) -> None:
    print(message, file=sys.stderr, flush=True)
