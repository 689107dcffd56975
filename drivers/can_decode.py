"""Decode CAN frames into model inputs by configuration: the DBC is parsed once, the hot path
is one dict lookup by arbitration ID and one cantools decode per mapped frame, memoised by
payload (decoding is a pure function of the bytes, and cyclic frames repeat theirs: half of
the bundled log's frames are repeats of one of their message's last `MEMO_PAYLOADS`).

Every frame ends in exactly one counter, so `frames_seen == frames_used + sum(rejected)`:
a frame is *used* if at least one of its mapped values was in range and went to the sink;
otherwise it is rejected for the first reason that applies, in this order:

- `bad_timestamp`: not finite or implausible (|t| >= 1e11 s);
- `timestamp_backwards`: earlier than the previous frame with a good timestamp (after
  `resync_after` such frames in a row the clock itself went back, e.g. an NTP step or
  concatenated logs: the decoder adopts the new timeline, counts a `timeline_resets`
  and tells `on_timeline_reset(old_s, new_s)`, so the sampler can follow);
- `timestamp_ahead`: more than `AHEAD_S` after the previous good one (a garbage time
  from the future would otherwise make the sampler skip ahead to it); after
  `resync_after` such frames in a row the bus really was silent that long, and the
  decoder goes on from the last of them (no reset: the time in between passed);
- `error_frame`, `remote_frame`: carry no signal data;
- `unknown_id`: not in the DBC; `unmapped_id`: in the DBC but feeds no input;
- `wrong_dlc`: payload length differs from the DBC's;
- `decode_error`: cantools cannot decode it;
- `no_mapped_signal`: a multiplexed frame whose multiplexer selects none of the mapped signals;
- `out_of_range`: every mapped value was NaN or outside its configured [min, max]
  (per-input counts of rejected values are kept as well, also for frames that were used).

Nothing here raises for a frame; a bad DBC or signal map raises once, at construction.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import can
import cantools

from packtherm.models.vehicle_inputs import VEHICLE_INPUTS

from .signal_map import SignalMapError, SignalSpec, check_against_dbc

REASONS = (
    "bad_timestamp",
    "timestamp_backwards",
    "timestamp_ahead",
    "error_frame",
    "remote_frame",
    "unknown_id",
    "unmapped_id",
    "wrong_dlc",
    "decode_error",
    "no_mapped_signal",
    "out_of_range",
)
(
    _BAD_TS,
    _BACKWARDS,
    _AHEAD,
    _ERROR_FRAME,
    _REMOTE_FRAME,
    _UNKNOWN,
    _UNMAPPED,
    _WRONG_DLC,
    _DECODE_ERROR,
    _NO_MAPPED,
    _OUT_OF_RANGE,
) = range(len(REASONS))
EXTENDED = 0x8000_0000  # key bit separating 29-bit from 11-bit identifiers
TS_LIMIT_S = 1e11  # |timestamp| beyond this (year ~5100) is garbage, not time
AHEAD_S = 600.0  # a frame this far after the last good one must be confirmed by the next
MEMO_PAYLOADS = 256  # decoded payloads kept per message (cleared when full: bounded memory)

# where used values go: sink(input_index, timestamp_s, used_value) (the 1 Hz sampler's add)
ValueSink = Callable[[int, float, float], None]


def load_dbc(path: str | Path) -> cantools.database.can.Database:
    """Parse a DBC (or any format cantools reads); errors name the file."""
    try:
        db = cantools.database.load_file(str(path), strict=True)
    except OSError as exc:
        raise SignalMapError(f"{path}: cannot read DBC ({exc.strerror})") from None
    except Exception as exc:  # cantools raises parser-specific types for bad files
        raise SignalMapError(f"{path}: not a valid DBC ({exc})") from None
    if not isinstance(db, cantools.database.can.Database):
        raise SignalMapError(f"{path}: not a CAN database")
    return db


def frame_key(arbitration_id: int, is_extended: bool) -> int:
    return arbitration_id | EXTENDED if is_extended else arbitration_id


class Decoder:
    """Frames in, used values out to `sink`; counters for health."""

    def __init__(
        self,
        db: cantools.database.can.Database,
        signals: Mapping[str, SignalSpec],
        sink: ValueSink,
        inputs: tuple[str, ...] = VEHICLE_INPUTS,
        resync_after: int = 20,
        on_timeline_reset: Callable[[float, float], None] | None = None,
        names: tuple[str, str] = ("config", "DBC"),
    ) -> None:
        """`signals` are checked against `db` here, once (`check_against_dbc`: a min or max
        the config left out is the DBC's); `names` (the config's and the DBC's) name them in
        that check's errors."""
        signals = check_against_dbc(dict(signals), db, *names)
        self.signals = signals
        by_name = {m.name: m for m in db.messages}
        grouped: dict[int, list[tuple[str, int, float, float, float, float]]] = {}
        messages: dict[int, Any] = {}
        for name, spec in signals.items():
            message = by_name[spec.message]
            key = frame_key(message.frame_id, message.is_extended_frame)
            messages[key] = message
            assert spec.min is not None and spec.max is not None  # check_against_dbc set them
            grouped.setdefault(key, []).append(
                (spec.signal, inputs.index(name), spec.scale, spec.offset, spec.min, spec.max)
            )
        # key -> (decode, payload length, ((signal, input index, scale, offset, lo, hi), ...),
        #         {payload bytes: decoded values})
        self._entries: dict[int, tuple[Any, int, tuple[Any, ...], dict[bytes, Any]]] = {
            k: (messages[k].decode_simple, messages[k].length, tuple(v), {})
            for k, v in grouped.items()
        }
        self._known = frozenset(frame_key(m.frame_id, m.is_extended_frame) for m in db.messages)
        self._sink = sink
        self._inputs = inputs
        self.mapped_inputs = tuple(signals)
        self._last_ts = -TS_LIMIT_S
        self._resync_after = resync_after
        self._on_reset = on_timeline_reset
        self._behind = 0  # frames in a row earlier than the last good one
        self._ahead = 0  # frames in a row more than AHEAD_S after it
        self.timeline_resets = 0
        self._used = [0]  # lists, so the hot loop counts through locals and health sees it live
        self._rejected = [0] * len(REASONS)
        self.values_out_of_range = [0] * len(inputs)

    @property
    def frames_used(self) -> int:
        return self._used[0]

    @property
    def rejected(self) -> dict[str, int]:
        return dict(zip(REASONS, self._rejected, strict=True))

    @property
    def frames_seen(self) -> int:
        return self._used[0] + sum(self._rejected)

    def feed(self, ts: float, msg: can.Message) -> None:
        """Decode one frame."""
        self.run(((ts, msg),))

    def run(self, frames: Iterable[tuple[float, can.Message]]) -> None:
        """Decode every frame: the hot loop (locals only; counters stay live)."""
        used_n, rej, oor = self._used, self._rejected, self.values_out_of_range
        entries_get, sink = self._entries.get, self._sink
        last, behind, ahead = self._last_ts, self._behind, self._ahead
        horizon = last + AHEAD_S if last > -TS_LIMIT_S else TS_LIMIT_S
        try:
            for ts, msg in frames:
                if not last <= ts < horizon:
                    if ts == ts and -TS_LIMIT_S < ts < last:  # finite: it went backwards
                        rej[_BACKWARDS] += 1
                        behind += 1
                        if behind >= self._resync_after:
                            last, behind = self._timeline_reset(last, ts), 0
                            horizon = last + AHEAD_S
                        continue
                    if not horizon <= ts < TS_LIMIT_S:
                        rej[_BAD_TS] += 1
                        continue
                    rej[_AHEAD] += 1  # far ahead: believed once the next frames say so
                    ahead += 1
                    if ahead >= self._resync_after:
                        last, ahead = ts, 0
                        horizon = last + AHEAD_S
                    continue
                last, behind, ahead = ts, 0, 0
                horizon = last + AHEAD_S
                arb = msg.arbitration_id
                key = arb | EXTENDED if msg.is_extended_id else arb
                entry = entries_get(key)
                if entry is None or msg.is_error_frame or msg.is_remote_frame:
                    rej[self._unusable(key, msg)] += 1
                    continue
                decode, length, mapped, memo = entry
                data = msg.data
                if len(data) != length:
                    rej[_WRONG_DLC] += 1
                    continue
                payload = bytes(data)
                values = memo.get(payload)
                if values is None:
                    try:
                        values = decode(data, False)
                    except Exception:  # cantools/bitstruct raise several types for bad payloads
                        rej[_DECODE_ERROR] += 1
                        continue
                    if len(memo) >= MEMO_PAYLOADS:
                        memo.clear()
                    memo[payload] = values
                used = present = False
                for signal, index, scale, offset, lo, hi in mapped:
                    try:
                        raw = values[signal]
                    except KeyError:  # multiplexed signal not present in this frame
                        continue
                    present = True
                    v = raw * scale + offset
                    if lo <= v <= hi:  # False for NaN
                        sink(index, ts, v)
                        used = True
                    else:
                        oor[index] += 1
                if used:
                    used_n[0] += 1
                else:
                    rej[_OUT_OF_RANGE if present else _NO_MAPPED] += 1
        finally:
            self._last_ts, self._behind, self._ahead = last, behind, ahead

    def _timeline_reset(self, old_s: float, new_s: float) -> float:
        self.timeline_resets += 1
        if self._on_reset is not None:
            self._on_reset(old_s, new_s)
        return new_s

    def _unusable(self, key: int, msg: can.Message) -> int:
        if msg.is_error_frame:
            return _ERROR_FRAME
        if msg.is_remote_frame:
            return _REMOTE_FRAME
        return _UNMAPPED if key in self._known else _UNKNOWN

    def counters(self) -> dict[str, Any]:
        """Health view: frames seen/used, rejected by reason, rejected values by input."""
        return {
            "frames_seen": self.frames_seen,
            "frames_used": self.frames_used,
            "rejected": self.rejected,
            "timeline_resets": self.timeline_resets,
            "values_out_of_range": {
                name: n for name, n in zip(self._inputs, self.values_out_of_range, strict=True)
            },
        }

    def can_filters(self) -> list[dict[str, Any]]:
        """python-can `can_filters` passing exactly the mapped IDs (SocketCAN: in the kernel)."""
        filters = []
        for key in sorted(self._entries):
            extended = bool(key & EXTENDED)
            filters.append(
                {
                    "can_id": key & ~EXTENDED,
                    "can_mask": 0x1FFF_FFFF if extended else 0x7FF,
                    "extended": extended,
                }
            )
        return filters
