"""Write a drive table as CAN traffic: a candump `-l` log at the DBC's cycle times.

Each DBC message is sent every `GenMsgCycleTime` ms over the drive's time span; a signal's
value at a frame time is the linear interpolation of its drive-log column (the table is
1 Hz, the fast frames are not), clipped to the signal's DBC range and quantised by
cantools exactly as the DBC says. Alive counters count frames. python-can writes the
file, so its suffix picks the format (`.log` candump, `.log.gz` compressed candump, ...).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path

import can
import cantools
import numpy as np
from numpy.typing import NDArray

# Drive-log column feeding each signal of the bundled DBC (deploy/can/packtherm.dbc).
# The pack is lumped (one cell temperature), so max, min and mean carry the same value.
DEFAULT_SIGNAL_COLUMNS: Mapping[str, Mapping[str, str]] = {
    "VCU_Drive": {
        "VehicleSpeed": "speed_kmh",
        "AccelPedalPos": "accel_pedal_pct",
        "BrakePedalPos": "brake_pedal_pct",
    },
    "BMS_PackStatus": {"PackCurrent": "current_a", "PackVoltage": "voltage_v"},
    "BMS_SOC": {"SOC": "soc_pct"},
    "BMS_CellTemp": {"CellTempMax": "temp_c", "CellTempMin": "temp_c", "CellTempMean": "temp_c"},
    "CCU_Ambient": {"AmbientAirTemp": "ambient_c"},
}
# Columns the drive-log format does not have; absent means 0 (pedal released).
OPTIONAL_COLUMNS = frozenset({"brake_pedal_pct"})
COUNTER_SUFFIX = "AliveCounter"


class CanLogError(ValueError):
    """The drive table, DBC and signal map do not fit together; the message says where."""


def frame_times_s(time_s: NDArray[np.float64], cycle_ms: int) -> NDArray[np.float64]:
    """Send times of a cyclic message over [time_s[0], time_s[-1]], first frame at time_s[0]."""
    span_ms = (float(time_s[-1]) - float(time_s[0])) * 1000.0
    n = int(np.floor(span_ms / cycle_ms + 1e-9)) + 1
    return float(time_s[0]) + np.arange(n) * (cycle_ms / 1000.0)


def _message_values(
    message: cantools.database.Message,
    columns: Mapping[str, str],
    drive_table: Mapping[str, NDArray[np.float64]],
    times_s: NDArray[np.float64],
) -> dict[str, NDArray[np.float64]]:
    time_s = np.asarray(drive_table["time_s"], dtype=float)
    values: dict[str, NDArray[np.float64]] = {}
    for sig in message.signals:
        column = columns.get(sig.name)
        if column is None and sig.name.endswith(COUNTER_SUFFIX):
            modulo = int(sig.maximum if sig.maximum is not None else 2**sig.length - 1) + 1
            values[sig.name] = (np.arange(len(times_s)) % modulo).astype(float)
            continue
        if column is None:
            raise CanLogError(f"signal {message.name}.{sig.name} has no drive-log column")
        if column not in drive_table:
            if column in OPTIONAL_COLUMNS:
                values[sig.name] = np.zeros(len(times_s))
                continue
            raise CanLogError(f"drive table has no column {column!r} for {message.name}.{sig.name}")
        col = np.asarray(drive_table[column], dtype=float)
        if not np.all(np.isfinite(col)):
            raise CanLogError(f"column {column!r} has non-finite values")
        v = np.interp(times_s, time_s, col)
        lo = -np.inf if sig.minimum is None else sig.minimum
        hi = np.inf if sig.maximum is None else sig.maximum
        values[sig.name] = np.clip(v, lo, hi)
    return values


def encode_frames(
    drive_table: Mapping[str, NDArray[np.float64]],
    db: cantools.database.Database,
    signal_columns: Mapping[str, Mapping[str, str]] = DEFAULT_SIGNAL_COLUMNS,
    channel: str = "vcan0",
    start_unix_s: float = 1.7e9,
) -> Iterator[can.Message]:
    """CAN messages of the drive in time order (ties by identifier), timestamps in UNIX s.

    Checks the table against the DBC and map before returning (errors raise here, not
    half-way through writing a file).
    """
    time_s = np.asarray(drive_table["time_s"], dtype=float)
    if time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise CanLogError("time_s must have at least two strictly increasing samples")
    per_message = []
    for name, columns in signal_columns.items():
        try:
            message = db.get_message_by_name(name)
        except KeyError:
            raise CanLogError(f"message {name!r} is not in the DBC") from None
        if not message.cycle_time:
            raise CanLogError(f"message {name!r} has no GenMsgCycleTime in the DBC")
        times = frame_times_s(time_s, int(message.cycle_time))
        per_message.append((message, times, _message_values(message, columns, drive_table, times)))
    return _in_time_order(per_message, channel, start_unix_s)


def _in_time_order(
    per_message: list[tuple[cantools.database.Message, NDArray[np.float64], dict]],
    channel: str,
    start_unix_s: float,
) -> Iterator[can.Message]:
    t_all = np.concatenate([t for _, t, _ in per_message])
    ids = np.concatenate([np.full(len(t), m.frame_id) for m, t, _ in per_message])
    which = np.concatenate([np.full(len(t), i) for i, (_, t, _) in enumerate(per_message)])
    index = np.concatenate([np.arange(len(t)) for _, t, _ in per_message])
    for j in np.lexsort((ids, t_all)):
        message, times, values = per_message[which[j]]
        k = index[j]
        data = message.encode({s: float(v[k]) for s, v in values.items()}, strict=True)
        yield can.Message(
            timestamp=round(start_unix_s + float(times[k]), 6),
            arbitration_id=message.frame_id,
            is_extended_id=message.is_extended_frame,
            data=data,
            channel=channel,
        )


def write_can_log(
    drive_table: Mapping[str, NDArray[np.float64]],
    dbc_path: str | Path,
    out_path: str | Path,
    channel: str = "vcan0",
    start_unix_s: float = 1.7e9,
    signal_columns: Mapping[str, Mapping[str, str]] = DEFAULT_SIGNAL_COLUMNS,
) -> int:
    """Write the drive as a CAN log (format by suffix, e.g. `.log`, `.log.gz`); frames written."""
    db = cantools.database.load_file(str(dbc_path))
    assert isinstance(db, cantools.database.can.Database), dbc_path  # a DBC, not a CDD
    frames = encode_frames(drive_table, db, signal_columns, channel, start_unix_s)
    n = 0
    with can.Logger(str(out_path)) as writer:
        for msg in frames:
            writer.on_message_received(msg)
            n += 1
    return n
