"""The input history: ring order, held stale values with their bits, persistence round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from packtherm.models.forecast.history import COLUMNS, InputHistory


def _tick(k: float) -> list[float]:
    return [10.0 * k, 500 + k, k, 0.1 * k, 0.9 - 0.001 * k, k % 100, 25.0, 25 + 0.01 * k]


def test_ring_keeps_the_last_ticks_in_order():
    h = InputHistory(capacity=5)
    for k in range(12):
        h.push(*_tick(k))
    assert len(h) == 5 and h.ticks == 12
    w = h.window(10)
    np.testing.assert_array_equal(w[:, 0], [70, 80, 90, 100, 110])
    np.testing.assert_array_equal(h.window(2)[:, 2], [10, 11])
    np.testing.assert_array_equal(h.latest(), _tick(11))
    w[:] = 0  # a copy: the history is unchanged
    assert h.latest()[0] == 110


def test_stale_values_are_held_and_marked():
    h = InputHistory(capacity=10)
    h.push(*_tick(1))
    t = _tick(2)
    t[0] = math.nan  # current went stale
    t[7] = math.inf  # and the temperature estimate is unusable
    h.push(*t)
    w = h.window(2)
    assert w[1, 0] == 10.0 and w[1, 7] == _tick(1)[7]  # held from the tick before
    assert w[1, 1] == 502  # the others are this tick's
    assert h.stale_window(2).tolist() == [0, (1 << 0) | (1 << 7)]


def test_a_channel_never_seen_is_filled_on_read():
    h = InputHistory(capacity=10)
    for k in range(4):
        t = _tick(k)
        if k < 2:
            t[3] = math.nan  # accel not there for the first two ticks
        t[5] = math.nan  # pedal never there
        h.push(*t)
    assert np.isnan(h.window(4)[0, 3])
    w = h.window(4, fill={"pedal_pct": 0.0})
    np.testing.assert_allclose(w[:, 3], [0.2, 0.2, 0.2, 0.3])  # back-filled from the first valid
    np.testing.assert_array_equal(w[:, 5], [0.0] * 4)


def test_round_trip_through_json_resumes_exactly():
    h = InputHistory(capacity=7)
    for k in range(10):
        t = _tick(k)
        if k == 8:
            t[2] = math.nan
        h.push(*t)
    d = json.loads(json.dumps(h.to_dict()))  # JSON-safe (no NaN tokens)
    back = InputHistory.from_dict(d)
    np.testing.assert_array_equal(back.window(7), h.window(7))
    np.testing.assert_array_equal(back.stale_window(7), h.stale_window(7))
    back.push(*_tick(10))
    h.push(*_tick(10))
    np.testing.assert_array_equal(back.window(7), h.window(7))
    assert back.ticks == 11 and d["columns"] == list(COLUMNS)


def test_from_dict_refuses_malformed_state():
    h = InputHistory(capacity=4)
    h.push(*_tick(0))
    good = h.to_dict()
    for change in ({"schema": "x"}, {"ticks": 3}, {"rows": [[1, 2]]}, {"columns": ["a"]}):
        with pytest.raises(ValueError, match="history"):
            InputHistory.from_dict({**good, **change})
    with pytest.raises(ValueError):
        InputHistory(capacity=1)
