"""The 1 Hz sampler: latest/mean/RMS per window, age, staleness and recovery, gaps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from packtherm.drivers.signal_map import SignalSpec
from packtherm.models.vehicle_inputs import VEHICLE_INPUTS
from packtherm.service.onboard.sampler import PHASE_S, Sampler

SPEED, CURRENT, TEMP = (VEHICLE_INPUTS.index(n) for n in ("speed_kmh", "current_a", "temp_c"))
SIGNALS = {
    "speed_kmh": SignalSpec("speed_kmh", "M", "S", 0, 150, sample="latest"),
    "current_a": SignalSpec("current_a", "M", "I", -1500, 1500, sample="mean"),
    "temp_c": SignalSpec("temp_c", "M", "T", -40, 100),
}


def make(stale_after_s=2.0, **kw):
    return Sampler(SIGNALS, stale_after_s, **kw)


def test_latest_mean_and_rms_over_the_second():
    s = make()
    s.add(SPEED, 100.0, 10.0)
    s.add(CURRENT, 100.0, 5.0)
    for k, (v, i) in enumerate([(11, 100.0), (12, -100.0), (13, 100.0), (14, -100.0)]):
        t = 100.25 + 0.2 * k
        s.add(SPEED, t, v)
        s.add(CURRENT, t, i)
    s.add(SPEED, 101.5, 99.0)  # closes the window of second 1
    out = s.take()
    first, second = out
    assert first.time_s == 100.0 and first.value[SPEED] == 10.0 and first.value[CURRENT] == 5.0
    assert second.time_s == 101.0
    assert second.value[SPEED] == 14  # latest
    assert second.value[CURRENT] == pytest.approx(0.0)  # mean of +-100
    assert second.current_rms_a == pytest.approx(100.0)  # not |mean|: heat needs mean of I^2
    assert second.age_s[SPEED] == pytest.approx(101.0 + PHASE_S - 100.85)
    assert not second.valid[TEMP] and math.isnan(second.value[TEMP])  # never seen
    assert math.isinf(second.age_s[TEMP])
    assert not second.valid[VEHICLE_INPUTS.index("soc_pct")]  # not mapped


def test_a_signal_that_stops_goes_stale_and_comes_back():
    s = make(stale_after_s=2.0)
    for t in range(0, 20):
        s.add(SPEED, float(t), float(t))  # speed keeps coming
        if t < 5 or t >= 12:
            s.add(TEMP, float(t), 30.0 + t)  # temperature stops for t = 5..11
    s.flush()
    out = s.take()
    by_t = {round(x.time_s): x for x in out}
    assert all(by_t[t].valid[SPEED] for t in range(20))
    # held while younger than stale_after_s (age counts from the tick, PHASE_S after t) ...
    assert by_t[5].valid[TEMP] and by_t[5].value[TEMP] == 34.0
    assert by_t[5].age_s[TEMP] == pytest.approx(1 + PHASE_S)
    # ... then stale: not valid, not reused
    assert by_t[6].age_s[TEMP] == pytest.approx(2 + PHASE_S)
    for t in range(6, 12):
        assert not by_t[t].valid[TEMP] and math.isnan(by_t[t].value[TEMP]), t
    # valid again as soon as it resumes
    for t in range(12, 20):
        assert by_t[t].valid[TEMP] and by_t[t].value[TEMP] == 30.0 + t
    assert s.stale_periods["temp_c"] == 1 and s.stale_periods["speed_kmh"] == 0


def test_mean_input_holds_its_last_window_mean_while_fresh():
    s = make(stale_after_s=2.5)
    s.add(CURRENT, 0.0, 10.0)
    s.add(CURRENT, 0.01, 20.0)  # same window as t=0 (phase)
    s.add(SPEED, 3.0, 1.0)  # windows 1, 2 (no current), 3
    s.flush()
    out = s.take()
    cur = [x.value[CURRENT] for x in out]
    assert cur[0] == cur[1] == cur[2] == 15.0  # held while its age <= 2.5 s
    assert out[2].age_s[CURRENT] == pytest.approx(2 + PHASE_S - 0.01)
    assert math.isnan(cur[3]) and math.isnan(out[3].current_rms_a)


def test_an_all_stale_gap_is_one_row_not_thousands():
    s = make()
    s.add(SPEED, 0.0, 1.0)
    s.add(SPEED, 1e6, 2.0)  # a day and a half later
    s.flush()
    out = s.take()
    times = [x.time_s for x in out]
    assert len(out) < 10
    assert times[-1] == 1e6 and out[-1].valid[SPEED]
    assert any(not x.valid[SPEED] for x in out)
    assert s.stale_periods["speed_kmh"] == 1


def test_an_explicit_origin_ticks_on_the_service_clock():
    s = make(origin=50.0, phase_s=0.0)
    s.add(SPEED, 50.5, 3.0)
    s.advance(52.2)  # the service's 1 Hz loop advancing on a quiet bus
    out = s.take()
    assert [x.time_s for x in out] == [50.0, 51.0, 52.0]
    assert not out[0].valid.any()  # nothing had arrived by 50.0
    assert out[1].valid[SPEED] and out[1].age_s[SPEED] == pytest.approx(0.5)
    assert out[2].valid[SPEED] and out[2].age_s[SPEED] == pytest.approx(1.5)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0, 0.99), st.sampled_from([SPEED, CURRENT, TEMP]), st.floats(-100, 100)
        ),
        min_size=1,
        max_size=80,
    ),
    st.floats(0.5, 5.0),
)
def test_property_valid_iff_fresh_and_times_increase(steps, stale):
    s = make(stale_after_s=stale)
    t = 1000.0
    last = {}
    for dt, i, v in steps:
        t += dt * 3
        s.add(i, t, v)
        last[i] = t
    s.flush()
    out = s.take()
    times = np.array([x.time_s for x in out])
    assert np.all(np.diff(times) > 0)
    offsets = times - times[0]
    assert np.allclose(offsets, np.round(offsets))  # whole seconds from the first frame
    for x in out:
        for i in (SPEED, CURRENT, TEMP):
            assert x.valid[i] == (x.age_s[i] <= stale)
            assert x.valid[i] or math.isnan(x.value[i])
    final = out[-1]
    for i, t_last in last.items():
        assert final.age_s[i] == pytest.approx(final.time_s + PHASE_S - t_last)


def test_shift_follows_a_clock_step_without_a_gap():
    s = make()
    for t in range(10):
        s.add(SPEED, 1000.0 + t, float(t))
    s.shift(1009.0, 400.0)  # the clock went back 609 s between two frames
    for t in range(10, 20):
        s.add(SPEED, 400.0 + (t - 9), float(t))
    s.flush()
    out = s.take()
    assert [x.elapsed_s for x in out] == list(range(20))
    assert all(x.valid[SPEED] for x in out)
    assert [x.value[SPEED] for x in out] == list(range(20))
    assert all(x.age_s[SPEED] == pytest.approx(PHASE_S) for x in out)
    assert out[10].time_s == pytest.approx(401.0)  # labels are on the new clock
