"""The dashboard's fleet state: bad input is rejected and counted, never kept or raised;
rows are most urgent first; a late page gets the history, an update only what is new."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from packtherm.service.dashboard import views
from packtherm.service.dashboard.fleet import Fleet

KEY = "vehicle/{}/bms/thermal/{}"


def estimate(v: str, tick: int, temp: float = 25.0) -> dict:
    return {"schema": "packtherm.estimate/1", "vehicle_id": v, "timestamp_unix_s": 1000.0 + tick,
            "tick": tick, "initialised": True, "temp_c": temp, "temp_sigma_k": 0.1,
            "soc_pct": 60.0, "temp_sensor_c": 25.0, "resets": 0}  # fmt: skip


def precool(v: str, tick: int, recommend: bool, lead: int | None, peak: float) -> dict:
    return {"schema": "packtherm.precool/1", "vehicle_id": v, "timestamp_unix_s": 1000.0 + tick,
            "tick": tick, "scenario": "recent", "recommend": recommend, "limit_c": 35.0,
            "lead_time_s": lead, "cooling_power_w": 1000.0 if recommend else 0.0}  # fmt: skip


def forecast(v: str, tick: int, peak: float) -> dict:
    temps = [25.0 + (peak - 25.0) * k / 119 for k in range(120)]
    return {"schema": "packtherm.forecast/1", "vehicle_id": v, "timestamp_unix_s": 1000.0 + tick,
            "tick": tick, "temp_now_c": 25.0,
            "scenarios": [{"scenario": "recent", "temps_c": temps, "peak_c": peak,
                           "peak_in_s": 120}]}  # fmt: skip


BAD = [
    ("vehicle/a/bms/thermal/estimate", {**estimate("a", 1), "temp_c": "hot"}),
    ("vehicle/a/bms/thermal/estimate", {**estimate("a", 1), "temp_c": math.nan}),
    ("vehicle/a/bms/thermal/estimate", {**estimate("b", 1)}),  # id differs from the key's
    ("vehicle/a/bms/thermal/forecast", {**forecast("a", 1, 30.0), "scenarios": [{"x": 1}]}),
    ("vehicle/a/bms/thermal/precool", {**precool("a", 1, True, 5, 30.0), "recommend": "yes"}),
    ("vehicle/a/bms/thermal/health", {"schema": "packtherm.health/1"}),
    ("vehicle/a/bms/thermal/nonsense", {}),
    ("vehicle/" + "x" * 65 + "/bms/thermal/estimate", estimate("x" * 65, 1)),
    ("vehicle/a\x1b[2J/bms/thermal/estimate", estimate("a\x1b[2J", 1)),
    ("somewhere/else", {}),
]


def test_bad_payloads_are_counted_not_kept():
    fleet = Fleet()
    for key, payload in BAD:
        assert not fleet.ingest(key, payload)
    assert sum(fleet.rejected.values()) == len(BAD) and not fleet.vehicles


@given(st.dictionaries(st.sampled_from(sorted(estimate("a", 1))), st.none() | st.booleans()
                       | st.integers() | st.floats() | st.text() | st.lists(st.integers())))  # fmt: skip
def test_any_estimate_shaped_junk_never_raises(junk):
    fleet = Fleet()
    ok = fleet.ingest(KEY.format("a", "estimate"), {**estimate("a", 1), **junk})
    assert ok or sum(fleet.rejected.values()) == 1
    fleet.read(lambda vs, rej: views.table(vs, rej, 0.0, 10.0))


def test_most_urgent_first_and_stale_last():
    clock = [0.0]
    fleet = Fleet(clock=lambda: clock[0])
    for v, rec, lead, peak in (("calm", False, None, 30.0), ("close", False, None, 34.5),
                               ("soon", True, 20, 36.0), ("now", True, 5, 38.0),
                               ("gone", True, 1, 40.0)):  # fmt: skip
        clock[0] = 100.0 if v != "gone" else 0.0
        for kind, p in (("estimate", estimate(v, 1)), ("forecast", forecast(v, 1, peak)),
                        ("precool", precool(v, 1, rec, lead, peak))):  # fmt: skip
            assert fleet.ingest(KEY.format(v, kind), p)
    table = fleet.read(lambda vs, rej: views.table(vs, rej, 101.0, 10.0))
    assert [r["vehicle"] for r in table["rows"]] == ["now", "soon", "close", "calm", "gone"]
    assert [r["stale"] for r in table["rows"]] == [False] * 4 + [True]
    fleet.set_alive({"now": True, "soon": True, "calm": False})  # calm's token went
    table = fleet.read(lambda vs, rej: views.table(vs, rej, 101.0, 10.0))
    assert {r["vehicle"] for r in table["rows"] if r["stale"]} == {"calm", "gone"}
    assert [r["alive"] for r in table["rows"] if r["vehicle"] == "close"] == [None]  # unknown


def test_history_for_a_late_page_and_only_new_points_after():
    fleet = Fleet()
    for tick in range(1, 2001):
        fleet.ingest(KEY.format("a", "estimate"), estimate("a", tick, 25.0 + tick / 1000))
    chart = fleet.read(lambda vs, rej: views.chart(vs["a"]))
    times = [p[1] for p in chart["points"]]
    assert times[-1] - times[0] <= 1800 and len(times) == 1801  # 30 minutes kept
    fleet.ingest(KEY.format("a", "estimate"), estimate("a", 2001))
    new = fleet.read(lambda vs, rej: views.chart(vs["a"], chart["seq"]))
    assert [p[5] for p in new["points"]] == [2001]
    assert not fleet.ingest(KEY.format("a", "estimate"), estimate("a", 1500))  # older
