"""A test protocol as a current schedule: constant-current segments, and their sampling.

Every protocol (HPPC, the low-rate OCV test) is a list of `Segment`s; `sample_schedule`
turns one into the sample times and currents that drive packtherm's TECM and the physics
reference alike, so both run one experiment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Segment:
    """A constant-current stretch of the schedule (discharge positive)."""

    duration_s: float
    current_a: float
    kind: str  # "charge", "rest", "pulse_discharge", "pulse_charge", "soc_step", ...
    c_rate: float = 0.0


def segment_edges_s(segments: list[Segment]) -> NDArray[np.float64]:
    """Start times of every segment plus the end time of the last (len = n + 1)."""
    return np.concatenate([[0.0], np.cumsum([s.duration_s for s in segments])])


def sample_schedule(
    segments: list[Segment], dt_s: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Sample the schedule at `dt_s`, with each current step kept sharp.

    Returns (time_s, current_a, segment_index). Each segment boundary appears twice, once
    with the old and once with the new current, 1 ms apart, so a linear-hold model sees a
    step (as a lab logger sampling fast around the edge would) rather than a ramp. A
    regular sample within 1.5 ms of the boundary gives way to it (a segment lasting a
    whole number of periods would otherwise end with a sample a rounding error before
    the next one's first, the same time in a CSV).
    """
    edges = segment_edges_s(segments)
    times: list[NDArray[np.float64]] = []
    currents: list[NDArray[np.float64]] = []
    index: list[NDArray[np.int64]] = []
    for k, seg in enumerate(segments):
        start, end = edges[k], edges[k + 1]
        t = np.arange(start, end, dt_s)
        t = np.concatenate([t[t < end - 1.5e-3], [end - 1e-3]])
        times.append(t)
        currents.append(np.full(len(t), seg.current_a))
        index.append(np.full(len(t), k, dtype=np.int64))
    times.append(np.array([edges[-1]]))
    currents.append(np.array([segments[-1].current_a]))
    index.append(np.array([len(segments) - 1], dtype=np.int64))
    return np.concatenate(times), np.concatenate(currents), np.concatenate(index)
