"""The onboard service's loop: CAN in, one pipeline tick per second, payloads out.

One control flow per tick, on either clock: the loop takes the samples the 1 Hz sampler
has closed (`Sampler.take`) and ticks the pipeline on them (`_process`).

- a live bus: a reader thread decodes frames into the sampler; the loop ticks on the
  monotonic clock (no drift: tick k is due at start + k s), closes the sampler's windows
  up to the frames' clock minus a small latency margin and takes them. A silent bus
  still ticks (every input stale: the estimator predicts).
- the frames' own clock: a log (`--log FILE --speed X`, replayed X times faster than it
  was recorded, 0 as fast as possible) or a bus that carries a replay with its recorded
  timestamps (the demo); the loop reads the frames itself, each window they close is a
  tick, and the run ends with the frames (the end of the log, or a replay gone quiet).

A gap of seconds without any sample (a silent bus in a log) is ticked through second by
second without forecasts, so the estimator's state and the input history stay on the
1 Hz grid; only the latest tick publishes, so a late loop catches up without a burst. A
tick that starts later than it was due is counted as an overrun. The estimator's state
and the input history are saved every `state.save_every_s` and on shutdown; SIGTERM or
SIGINT finish the tick, publish a last health payload (the counters as the run ends),
save, close the bus and the Zenoh session and return 0.

The state is the vehicle's own file (`StateKeeper`); one found on start is resumed at the
first tick only if that tick comes after it on the frames' clock (`resume`), and then the
downtime is ticked through like a gap. Payload stamps that step away from the seconds
ticked (a wall clock set back or forward, a log that jumps) carry `clock_step_s`
(`clock.StampWatch`).
"""

from __future__ import annotations

import hashlib
import logging
import math
import resource
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from packtherm.drivers.bus_source import BusSource
from packtherm.drivers.can_decode import Decoder, load_dbc
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.log_source import LogSource
from packtherm.drivers.model_file import load_model
from packtherm.models.vehicle_inputs import PLAN_INPUTS, VEHICLE_INPUTS
from packtherm.service.onboard import payloads
from packtherm.service.onboard.clock import StampWatch, SteadyTime
from packtherm.service.onboard.config import ServiceConfig
from packtherm.service.onboard.pipeline import Pipeline, TickResult
from packtherm.service.onboard.sampler import Sample, Sampler
from packtherm.service.onboard.sd_notify import Notifier
from packtherm.service.onboard.state_keeper import StateKeeper

log = logging.getLogger("packtherm.service")

LATENCY_MARGIN_S = 0.15  # a live window closes this long after its end (frame latency)
MAX_TICKED_GAP_S = 600  # a longer gap is one tick of its length, not one per second
MAX_GAP_DT_S = 86400.0  # ... of at most a day: at rest, a day is as good as forever


class PayloadSink(Protocol):
    """Where payloads go (the Zenoh publisher, or a list in tests)."""

    def put(self, kind: str, payload: dict[str, Any]) -> bool: ...


@dataclass
class RunStats:
    ticks: int = 0
    published: dict[str, int] = field(default_factory=dict)
    overruns: int = 0
    gap_ticks: int = 0
    tick_compute_s: list[float] = field(default_factory=list)  # pipeline only
    tick_total_s: list[float] = field(default_factory=list)  # pipeline, payloads, publishing


class Runner:
    """Runs the service until the log ends or `stop()` is called."""

    def __init__(
        self,
        config: ServiceConfig,
        sink: PayloadSink,
        *,
        log_path: str | Path | None = None,
        speed: float = 1.0,
        frame_source: Any = None,
        notifier: Notifier | None = None,
        on_tick: Callable[[TickResult], None] | None = None,
        bus_factory: Callable[..., Any] | None = None,
        save_state: bool = True,
        keep_tick_times: bool = False,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        """`wall_clock` is the live loop's UNIX time (frames are stamped on it; tests step it)."""
        self.config = config
        self.sink = sink
        self.log_path = Path(log_path) if log_path is not None else None
        self.speed = speed
        self.frame_source = frame_source  # a CanSource ticked on its frames' clock
        self.notifier = notifier or Notifier()
        self.on_tick = on_tick
        self.bus_factory = bus_factory
        self.keep_tick_times = keep_tick_times
        self.wall = wall_clock
        self.stats = RunStats()
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._source: Any = None
        self._ready = False
        self._grid_said = False  # the first excursion beyond the cell's grid is logged once
        self._ticked = self._health_ticked = 0  # the last tick published, and its health
        self.cell_sha256 = _sha256(config.cell_path)
        self.model_sha256 = _sha256(config.model_path)
        cell = load_cell_parameters(config.cell_path)
        self.pipeline = Pipeline(config, cell, load_model(config.model_path))
        self.db = load_dbc(config.can.dbc_path)
        hashes = {"cell_sha256": self.cell_sha256, "model_sha256": self.model_sha256}
        self.state = StateKeeper(config.state_dir, config.vehicle_id, hashes,
                                 config.state_max_age_s, config.save_every_s, save_state)  # fmt: skip
        self.stamps = StampWatch()
        self._steady: SteadyTime | None = None  # live: frame times past wall-clock steps
        self._step: float | None = None  # this tick's clock step, flagged in its payloads
        self._first_tick = True
        self.sampler = Sampler(
            config.can.signals, config.can.stale_after_s, origin_at=self._first_time
        )
        self.decoder = Decoder(
            self.db,
            config.can.signals,
            self.sampler.add,
            on_timeline_reset=self.sampler.shift,
            names=(config.source, config.can.dbc_path.name),
        )
        self._lock = threading.Lock()  # live: the reader thread feeds, the loop takes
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
        return self.state.path

    def resume(self) -> str:
        """Lock the vehicle's state and look for one to resume at the first tick; what was
        found (the decision is logged at the first tick, and kept in health)."""
        return self.state.find()

    def run(self) -> int:
        """The loop (module docstring); returns the exit status (0)."""
        try:
            if self._frames_clock:
                self._run_frames()
            else:
                self._run_live()
        finally:
            if self._ticked != self._health_ticked:  # the counters as the run ends
                vid, stamp = self.config.vehicle_id, self.stamps.last_stamp_s
                self._put(
                    "health", payloads.health_payload(vid, stamp, self._ticked, self.health())
                )
            if not self._first_tick:  # a run that never ticked leaves the state as it was
                self._save(force=True)
            self.state.close()
            self.notifier.stopping()
        return 0

    def _first_time(self, t: float) -> float:
        """The sampler's first window for a first value at `t`: settles a waiting resume."""
        self._settle(t)
        return self.state.resume.origin(t)

    def _settle(self, t: float) -> None:
        """Decide on a state found at start (`resume`), once, and say what was decided."""
        resume = self.state.resume
        if resume.settled:
            return
        reason = resume.settle(t)
        if resume.state is None:
            if resume.reason.startswith("not resumed"):
                log.warning("state %s: %s", self.state_path, reason)
            return
        try:
            self.pipeline.restore(resume.state["pipeline"])
        except (KeyError, ValueError, TypeError) as exc:
            resume.state, resume.gap_s = None, 0
            resume.reason = f"not resumed: corrupt ({type(exc).__name__}: {exc})"
            log.warning("state %s: %s", self.state_path, resume.reason)
            return
        self.stamps.last_stamp_s = resume.tick_time_s
        log.warning("state %s: %s", self.state_path, reason)

    # ------------------------------------------------------------------ log time

    def _run_frames(self) -> None:
        """Each window the frames close is a tick, run here as the frames are read."""
        if self.frame_source is not None:
            self._source = self.frame_source
        else:
            assert self.log_path is not None  # the frames' clock: a log or a frame source
            self._source = LogSource(self.log_path, speed=None if self.speed == 0 else self.speed)
        feed, take = self.decoder.feed, self.sampler.take
        with self._source as source:
            for ts, msg in source:
                feed(ts, msg)
                samples = take()
                if samples:
                    self._process(samples)
                if self._stop.is_set():
                    return
            self.sampler.flush()
            self._process(take())

    # ------------------------------------------------------------------ live bus

    def _run_live(self) -> None:
        """A reader thread feeds the decoder; the loop ticks on the monotonic clock and
        takes the windows closed up to then."""
        can = self.config.can
        kwargs: dict[str, Any] = dict(can.bus_options)
        if self.bus_factory is not None:
            kwargs["bus_factory"] = self.bus_factory
        self._source = BusSource(
            can.interface, can.channel, can_filters=self.decoder.can_filters(), **kwargs
        )
        reader = threading.Thread(target=self._read_bus, name="can-reader", daemon=True)
        self._steady = steady = SteadyTime(self.wall)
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
                        self.sampler.advance(steady.now() - LATENCY_MARGIN_S)
                    samples = self.sampler.take()
                self._process(samples or [self._stale_sample()])
        reader.join(timeout=1.0)

    def _read_bus(self) -> None:
        lock, feed = self._lock, self.decoder.feed
        assert self._steady is not None
        steady = self._steady.frame
        for ts, msg in self._source:
            with lock:
                feed(steady(ts), msg)
            if self._stop.is_set():
                return

    def _stale_sample(self) -> Sample:
        """A tick with no valid input (nothing came from the bus this second)."""
        return self._stale_at(-1)

    # ------------------------------------------------------------------ ticks

    def _process(self, samples: list[Sample]) -> None:
        """Tick every sample (and the seconds a gap skipped), publish the latest, stamped
        with its time on the frames' clock (a log's own time in a replay)."""
        ticks: list[tuple[Sample, float]] = []
        for s in samples:
            # on the frames' clock a silent stretch comes as one sample after a gap; on
            # the wall clock the loop itself ticked through it; the downtime before a
            # resumed state's first tick is such a gap either way
            gap = 1
            if self._first_tick:
                self._first_tick = False
                self._settle(self._stamp(s))
                gap = max(1, self.state.resume.gap_s)
            elif self._last_k is not None and self._frames_clock and s.elapsed_s >= 0:
                gap = s.elapsed_s - self._last_k
            if gap > MAX_TICKED_GAP_S:
                ticks.append((s, min(float(gap), MAX_GAP_DT_S)))
            else:
                for j in range(1, gap):  # gap > 1 only after a first sample set _last_k
                    ticks.append((self._stale_at((self._last_k or 0) + j), 1.0))
                    self.stats.gap_ticks += 1
                ticks.append((s, 1.0))
            if s.elapsed_s >= 0:  # a synthesised stale tick is not on the frames' grid
                self._last_k = s.elapsed_s
            self._valid = dict(zip(VEHICLE_INPUTS, s.valid.tolist(), strict=True))
        for n, (s, dt) in enumerate(ticks):
            last = n == len(ticks) - 1
            t0 = time.perf_counter()
            result = self.pipeline.tick(s, dt, forecast=last)
            self.stats.ticks += 1
            self.stamps.ticked(dt)
            if self.keep_tick_times and last:
                self.stats.tick_compute_s.append(result.compute_s)
            if last:
                stamp = self._stamp(s)
                self._step = self.stamps.check(stamp)
                self._publish(result, stamp)
                if self.keep_tick_times:
                    self.stats.tick_total_s.append(time.perf_counter() - t0)
                if self.on_tick is not None:
                    self.on_tick(result)
        self._save()

    def _stamp(self, s: Sample) -> float:
        """A sample's time for its payloads: on the frames' clock (live: the wall clock as
        it is now), or now for a tick the bus gave nothing to."""
        if not math.isfinite(s.time_s):
            return self.wall()
        return s.time_s if self._steady is None else self._steady.to_wall(s.time_s)

    def _stale_at(self, k: int) -> Sample:
        n = len(VEHICLE_INPUTS)
        return Sample(
            math.nan, k, np.full(n, math.nan), np.full(n, math.inf), np.zeros(n, bool), math.nan
        )

    def _publish(self, r: TickResult, now: float) -> None:
        vid, tick = self.config.vehicle_id, r.tick
        self._put("estimate", payloads.estimate_payload(vid, now, tick, r.estimate, r.inputs))
        if r.forecasts:
            self._put(
                "forecast",
                payloads.forecast_payload(
                    vid, now, tick, r.estimate.temp_c, r.forecasts, r.inputs.plan
                ),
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
        self._ticked = tick
        if tick == 1 or tick % int(self.config.health_every_s) == 0:
            self._put("health", payloads.health_payload(vid, now, tick, self.health()))
            self._health_ticked = tick
        if not self._grid_said and self.pipeline.excursions.outside:
            self._grid_said = True
            log.warning("vehicle %s: %s", vid, self.pipeline.excursions.summary())
        if r.estimate.initialised:
            if not self._ready:
                self._ready = True
                self.notifier.ready(f"first tick done, vehicle {vid}")
            self.notifier.watchdog()

    def _put(self, kind: str, payload: dict[str, Any]) -> None:
        if self._step is not None:
            payload["clock_step_s"] = self._step
        if self.sink.put(kind, payload):
            self.stats.published[kind] = self.stats.published.get(kind, 0) + 1

    def _save(self, force: bool = False) -> None:
        last = self.stamps.last_stamp_s
        if math.isfinite(last) and self.state.due(force):  # (nothing ticked: nothing to save)
            self.state.save({"tick_time_s": last, "pipeline": self.pipeline.state()})

    # ------------------------------------------------------------------ health

    def health(self) -> dict[str, Any]:
        """The health payload's body: each part's own counters, and the loop's."""
        stale_now = [
            n
            for n in VEHICLE_INPUTS
            if n in self.config.can.signals and not self._valid.get(n) and n not in PLAN_INPUTS
        ]
        source = self._source.counters() if self._source is not None else {}
        counters = getattr(self.sink, "counters", None)
        return {
            "uptime_s": round(time.monotonic() - self._started, 1),
            "ticks": self.stats.ticks,
            "tick_overruns": self.stats.overruns,
            "gap_ticks": self.stats.gap_ticks,
            "can": {**self.decoder.counters(), **source},
            "stale_inputs": stale_now,
            "stale_periods": self.sampler.counters(),
            "missing_inputs": self.config.missing_inputs(),
            **self.pipeline.health(),
            "published": dict(self.stats.published),
            "zenoh": counters() if callable(counters) else {},
            "state": self.state.counters(),
            "clock_steps": self.stamps.counters(),
            "rss_mb": round(rss_mb(), 2),
            "files": {
                "cell": {"path": str(self.config.cell_path), "sha256": self.cell_sha256},
                "model": {"path": str(self.config.model_path), "sha256": self.model_sha256},
            },
        }


def rss_mb() -> float:
    """This process's resident memory now (Linux /proc), else its peak."""
    try:
        with open("/proc/self/statm", "rb") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def print_err(message: str) -> None:
    print(message, file=sys.stderr, flush=True)
