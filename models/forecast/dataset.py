"""Drives for training and evaluation: the `Drive`, splits, training arrays.

A `Drive` is one contiguous 1 Hz stretch of a drive log with its vehicle (pack layout,
cooling hA per cell) and split, made from the log's columns by `drive_from_table`. The
files (drive logs, and the reference-drive manifest of `tools/reference_drives.py`: per
drive its csv, split, pack and cooling) are read by `packtherm.drivers.drive_sets`.

Splits are whole drives (the manifest's) or, for logs without one, contiguous blocks of
each log, 70/15/15 % in time order (`block_splits`), never shuffled samples. Training
reads only `train`, model selection only `val`; `test` is for the reported figures.
Every training row and closed-loop window lies inside one drive's block, so no
regressor of one split reads a sample of another.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import PackLayout

from .channels import CHANNELS, I_AMBIENT, FeatureContext, feature_matrix
from .network import NarxSpec, regressors
from .thermal import heat_from_temperature

SPLITS = ("train", "val", "test")


class DatasetError(ValueError):
    """A drive list, manifest or log cannot be used; the message names it."""


@dataclass(frozen=True)
class Drive:
    """A 1 Hz stretch of a drive log: raw channels (n, len(CHANNELS)), true temperature."""

    name: str
    split: str
    pack: PackLayout
    cooling_w_per_k: float
    time_s: NDArray[np.float64]
    raw: NDArray[np.float64]
    temp_c: NDArray[np.float64]
    source: str = ""
    sha256: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.time_s)

    @property
    def ctx(self) -> FeatureContext:
        return FeatureContext(self.pack, self.cooling_w_per_k)

    @property
    def ambient_c(self) -> NDArray[np.float64]:
        return self.raw[:, I_AMBIENT]

    @property
    def rise_k(self) -> float:
        return float(np.max(self.temp_c) - self.temp_c[0])

    def block(self, start: int, stop: int, split: str) -> Drive:
        """Samples start..stop-1 as a drive of `split`."""
        return replace(
            self,
            name=f"{self.name}[{start}:{stop}]",
            split=split,
            time_s=self.time_s[start:stop],
            raw=self.raw[start:stop],
            temp_c=self.temp_c[start:stop],
            info={**self.info, "block": [start, stop]},
        )


def drive_from_table(
    log: Mapping[str, NDArray[np.float64]],
    pack: PackLayout,
    cooling_w_per_k: float,
    split: str = "test",
    name: str = "drive",
    source: str = "",
    sha256: str = "",
    info: dict[str, Any] | None = None,
) -> Drive:
    """A drive log's columns (the drive-log CSV's names, 1 Hz) as a `Drive`."""
    t = np.asarray(log["time_s"], dtype=float)
    if len(t) < 2 or not np.allclose(np.diff(t), 1.0, atol=1e-6):
        raise DatasetError(
            f"{source or name}: the forecaster needs 1 Hz samples (time_s steps of 1 s)"
        )
    raw = np.column_stack(
        [
            log["current_a"],
            log["voltage_v"],
            log["speed_kmh"],
            log["accel_mps2"],
            np.asarray(log["soc_pct"]) / 100.0,
            log["accel_pedal_pct"],
            log["ambient_c"],
        ]
    )
    assert raw.shape[1] == len(CHANNELS)
    return Drive(
        name, split, pack, float(cooling_w_per_k), t, raw, np.asarray(log["temp_c"], dtype=float),
        source, sha256, dict(info or {}),
    )  # fmt: skip


def block_splits(drive: Drive, fractions: Sequence[float] = (0.7, 0.15, 0.15)) -> list[Drive]:
    """A log cut into contiguous train / val / test blocks in time order."""
    if len(fractions) != 3 or abs(sum(fractions) - 1.0) > 1e-9 or min(fractions) < 0:
        raise DatasetError(
            f"split fractions must be three non-negative shares summing to 1, got {fractions}"
        )
    n = len(drive)
    a = round(n * fractions[0])
    b = round(n * (fractions[0] + fractions[1]))
    return [
        drive.block(lo, hi, s)
        for lo, hi, s in ((0, a, "train"), (a, b, "val"), (b, n, "test"))
        if hi > lo
    ]


def of_split(drives: Iterable[Drive], split: str) -> list[Drive]:
    return [d for d in drives if d.split == split]


def data_hash(drives: Iterable[Drive]) -> str:
    """sha256 over the drives' names, splits, blocks, vehicles and file hashes."""
    h = hashlib.sha256()
    for d in drives:
        key = [d.name, d.split, str(d.pack), d.cooling_w_per_k, d.sha256, d.info.get("block")]
        h.update(json.dumps(key).encode())
    return h.hexdigest()


# ---------------------------------------------------------------- training arrays


def feedback_signal(spec: NarxSpec, temp_c, ambient_c) -> NDArray[np.float64]:
    return temp_c - ambient_c if spec.feedback == "temp_rel_k" else np.asarray(temp_c, float)


def targets(spec: NarxSpec, drive: Drive) -> NDArray[np.float64]:
    """The model's output series on a drive (index 0 undefined for increment and heat)."""
    fb = feedback_signal(spec, drive.temp_c, drive.ambient_c)
    if spec.form == "heat":
        return heat_from_temperature(
            drive.temp_c,
            drive.ambient_c,
            drive.cooling_w_per_k,
            spec.thermal_mass_j_per_k,  # type: ignore[arg-type]
        )
    if spec.target == "increment":
        return np.concatenate([[np.nan], np.diff(fb)])
    return fb


@dataclass(frozen=True)
class OpenLoop:
    """Open-loop (series-parallel) rows: physical regressors (n, n_regressors) and targets."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.y)


def open_loop_rows(spec: NarxSpec, drives: Iterable[Drive], stride: int = 1) -> OpenLoop:
    """Every `stride`-th sample of each drive whose delays lie inside that drive."""
    xs, ys = [], []
    lag = max(spec.max_input_delay, spec.max_feedback_delay, 1)
    for d in drives:
        if len(d) <= lag:
            continue
        rows = np.arange(lag, len(d), stride)
        feats = feature_matrix(spec.inputs, d.raw, d.ctx)
        fb = feedback_signal(spec, d.temp_c, d.ambient_c)
        xs.append(regressors(spec, feats, fb, rows))
        ys.append(targets(spec, d)[rows])
    if not xs:
        raise DatasetError("no drive is longer than the model's delays")
    return OpenLoop(np.concatenate(xs), np.concatenate(ys))


@dataclass(frozen=True)
class Windows:
    """Closed-loop windows: everything `closed_loop.run_batch` needs, plus the truth.

    x_ext (W, dmax + H, n_inputs), temp_past_c / ambient_past_c (W, P), ambient_future_c
    and temp_true_c (W, H), cooling_w_per_k (W,), and which drive and origin each is.
    """

    x_ext: NDArray[np.float64]
    temp_past_c: NDArray[np.float64]
    ambient_past_c: NDArray[np.float64]
    ambient_future_c: NDArray[np.float64]
    temp_true_c: NDArray[np.float64]
    cooling_w_per_k: NDArray[np.float64]
    drive: NDArray[np.intp]
    origin: NDArray[np.intp]

    def __len__(self) -> int:
        return len(self.origin)


def origins(n: int, lag: int, horizon_s: int, stride: int, first: int = 0) -> NDArray[np.intp]:
    """Origins n0 with lag history before them and a whole horizon after, every `stride`."""
    start = max(lag, first)
    return np.arange(start, n - horizon_s, stride, dtype=np.intp)


def closed_loop_windows(
    spec: NarxSpec,
    drives: Sequence[Drive],
    horizon_s: int,
    stride: int,
    first: int = 0,
) -> Windows:
    """Windows at origins every `stride` s of each drive (all inside the drive)."""
    dmax, p = spec.max_input_delay, spec.max_feedback_delay
    lag = max(dmax, p - 1)
    parts: dict[str, list] = {k: [] for k in Windows.__dataclass_fields__}
    for k, d in enumerate(drives):
        o = origins(len(d), lag, horizon_s, stride, first)
        if not len(o):
            continue
        feats = feature_matrix(spec.inputs, d.raw, d.ctx)
        steps = np.arange(1 - dmax, horizon_s + 1)
        past = np.arange(1 - p, 1)
        fut = np.arange(1, horizon_s + 1)
        parts["x_ext"].append(feats[o[:, None] + steps])
        parts["temp_past_c"].append(d.temp_c[o[:, None] + past])
        parts["ambient_past_c"].append(d.ambient_c[o[:, None] + past])
        parts["ambient_future_c"].append(d.ambient_c[o[:, None] + fut])
        parts["temp_true_c"].append(d.temp_c[o[:, None] + fut])
        parts["cooling_w_per_k"].append(np.full(len(o), d.cooling_w_per_k))
        parts["drive"].append(np.full(len(o), k, dtype=np.intp))
        parts["origin"].append(o)
    if not parts["origin"]:
        raise DatasetError(f"no drive is longer than the delays plus a {horizon_s} s horizon")
    return Windows(**{k: np.concatenate(v) for k, v in parts.items()})
