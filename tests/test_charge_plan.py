"""A charge the timetable announces (`ChargePlan`): its steps in the horizon, the drive's
charges as a timetable lists them, the heat the forecast gives it (checked against the
TECM held at that current), and the live path: three CAN signals to the forecast payload
and to the advice, which looks ahead to the charge's end.
"""

from __future__ import annotations

import math

import can
import cantools
import numpy as np
import pytest
import yaml
from service_helpers import check_payload, cut_log
from test_service_runner import run_log

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.model_file import load_model
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.forecast import Forecaster, InputHistory
from packtherm.models.forecast.charge_plan import ChargePlan, ChargePlanError, charge_windows
from packtherm.models.forecast.precool import _seconds
from packtherm.models.forecast.thermal import thermal_factors
from packtherm.models.units import KELVIN
from packtherm.service.onboard.config import ConfigError, load_config

PACK = PackLayout(160, 5)


@pytest.mark.parametrize(
    ("args", "field"),
    [((math.nan, 300, -200), "start_in_s"), ((10, 0, -200), "duration_s"),
     ((10, 300, 50), "current_a"), ((10, math.inf, -200), "duration_s")],
)  # fmt: skip
def test_a_plan_that_cannot_be_a_charge_is_refused_naming_the_field(args, field):
    with pytest.raises(ChargePlanError, match=rf"charge plan {field}="):
        ChargePlan(*args)


def test_the_steps_a_plan_covers():
    steps = ChargePlan(10.0, 30.0, -100.0).steps(120)
    assert np.flatnonzero(steps).tolist() == list(range(10, 40))  # steps ending at 11..40 s
    assert np.flatnonzero(ChargePlan(-50.0, 60.0, -100.0).steps(120)).tolist() == list(range(10))
    assert not ChargePlan(200.0, 60.0, -100.0).steps(120).any()  # beyond the horizon


def test_a_drives_charges_as_a_timetable_lists_them():
    t = np.arange(1000.0)
    speed, current = np.full(1000, 30.0), np.full(1000, 50.0)
    speed[400:700], current[400:700] = 0.0, -120.0  # a terminus charge
    speed[800:830], current[800:830] = 0.0, -10.0  # 30 s of regeneration at a stop: not one
    (w,) = charge_windows(t, speed, current)
    assert (w.start_s, w.end_s, w.current_a) == (400.0, 700.0, -120.0)
    assert w.plan_at(99.0, notice_s=300) is None  # not announced yet
    assert w.plan_at(150.0, notice_s=300) == ChargePlan(250.0, 300.0, -120.0)
    assert w.plan_at(500.0, notice_s=300) == ChargePlan(-100.0, 300.0, -120.0)
    assert w.plan_at(700.0, notice_s=300) is None  # over


def _forecaster() -> Forecaster:
    cell = load_cell_parameters(bundled(DEFAULT_CELL))
    return Forecaster(load_model(bundled("models/narx-city-bus.npz")), cell, PACK, 0.1)


@pytest.mark.parametrize("c_rate", [1.0, 3.0])
def test_a_planned_charges_heat_is_the_tecm_held_at_its_current(c_rate):
    """Independent of the settled-state shortcut: the TECM stepped at the charge's current
    (isothermal) until its RC branches have settled gives the same heat at the SOC it
    reached."""
    fc = _forecaster()
    cell = fc.cell
    tecm = Tecm(cell, PACK, 0.1)
    i_pack = -c_rate * cell.capacity_ah * PACK.parallel
    temp_c, state = 30.0, tecm.rest_state(0.6, 30.0)
    for _ in range(200):  # 200 s: a few of the slow branch's time constants
        res = tecm.step_pack(state, i_pack, 1.0, temp_c + KELVIN)
        state = res.state._replace(temp_k=temp_c + KELVIN)
    planned = fc.planned_charge_heat_w(state.soc, temp_c, ChargePlan(0.0, 300.0, i_pack))
    assert planned == pytest.approx(res.heat_w, rel=0.02), (planned, res.heat_w)


def _history(n: int = 300) -> InputHistory:
    """A bus driving steadily at 25 degC (pack channels), SOC 60 %."""
    h = InputHistory(capacity=n)
    rng = np.random.default_rng(3)
    for k in range(n):
        current = 150.0 + 100.0 * math.sin(k / 9.0) + rng.normal(0.0, 20.0)
        h.push(current, 160 * 3.25, 30.0, 0.0, 0.6, 20.0, 25.0, 25.0 + 0.002 * k)
    return h


def test_the_forecast_heats_at_the_plans_rate_over_its_steps_only():
    fc = _forecaster()
    hist, t_now = _history(), 25.6
    plain = fc.forecast(hist, t_now, "heat-average").temps_c
    plan = ChargePlan(30.0, 60.0, -3.0 * fc.cell.capacity_ah * PACK.parallel)
    planned = fc.forecast(hist, t_now, "heat-average", plan=plan).temps_c
    assert np.array_equal(planned[:30], plain[:30])  # before it starts: unchanged
    far = fc.forecast(hist, t_now, "heat-average", plan=ChargePlan(300.0, 60.0, -100.0))
    assert np.array_equal(far.temps_c, plain)  # beyond the horizon: unchanged
    heat_w = fc.planned_charge_heat_w(0.6, t_now, plan)
    decay, k_per_w = thermal_factors(0.1, fc.model.spec.thermal_mass_j_per_k)
    rise = np.diff(planned[29:90])  # the charge's steps
    expected = (planned[29:89] - 25.0) * (decay - 1.0) + heat_w * k_per_w
    assert np.allclose(rise, expected, rtol=1e-9, atol=1e-12)
    assert planned[89] > plain[89] + 0.5  # a 3C charge for a minute: ~0.6 K more
    doubled = fc.forecast(hist, t_now, "heat-average", plan=plan, plan_heat_gain=2.0).temps_c
    expected = (doubled[29:89] - 25.0) * (decay - 1.0) + 2.0 * heat_w * k_per_w
    assert np.allclose(np.diff(doubled[29:90]), expected, rtol=1e-9, atol=1e-12)


ROUTE = """
BO_ 1200 RC_ChargePlan: 8 RC
 SG_ ChargeIn : 0|16@1- (1,0) [-3600|3600] "s" PACKTHERM
 SG_ ChargeDuration : 16|16@1+ (1,0) [0|3600] "s" PACKTHERM
 SG_ ChargeCurrent : 32|16@1- (0.1,0) [-3000|3000] "A" PACKTHERM
"""
PLAN_FROM_S, CHARGE_AT_S, LOG_S = 60, 150, 200


def _route_config(tmp_path):
    dbc = tmp_path / "bus-with-route.dbc"
    dbc.write_text(bundled("can/packtherm.dbc").read_text() + ROUTE)
    doc = yaml.safe_load(bundled("config/default.yaml").read_text())
    doc["can"]["dbc"] = str(dbc)
    doc["state"] = {"dir": str(tmp_path / "state")}
    for name, signal, lo, hi in (("charge_in_s", "ChargeIn", -3600, 3600),
                                 ("charge_duration_s", "ChargeDuration", 0, 3600),
                                 ("charge_current_a", "ChargeCurrent", -3000, 3000)):  # fmt: skip
        doc["signals"][name] = {"message": "RC_ChargePlan", "signal": signal, "min": lo,
                                "max": hi, "sample": "latest"}  # fmt: skip
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(doc))
    return load_config(path, env={}), dbc


def _log_with_plan(tmp_path, dbc, current_a: float):
    base = cut_log(tmp_path / "drive.log", 0.0, LOG_S)
    frames = list(can.LogReader(str(base)))
    msg = cantools.database.load_file(str(dbc)).get_message_by_name("RC_ChargePlan")
    t0 = frames[0].timestamp
    plan = [can.Message(timestamp=t0 + k + 0.5, arbitration_id=msg.frame_id, is_extended_id=False,
                        data=msg.encode({"ChargeIn": CHARGE_AT_S - k, "ChargeDuration": 300,
                                         "ChargeCurrent": current_a}))
            for k in range(PLAN_FROM_S, LOG_S - 1)]  # fmt: skip
    out = tmp_path / f"drive-plan{current_a:g}.log"
    with can.Logger(str(out)) as logger:
        for m in sorted(frames + plan, key=lambda m: m.timestamp):
            logger.on_message_received(m)
    return base, out


def test_a_charge_announced_on_can_reaches_the_forecast_and_its_payload(tmp_path):
    config, dbc = _route_config(tmp_path)
    assert not {"charge_in_s", "charge_duration_s", "charge_current_a"} & set(
        config.missing_inputs()
    )
    base, planned_log = _log_with_plan(tmp_path, dbc, current_a=-300.0)
    cached = _seconds.cache_info().currsize
    _, planned = run_log(config, planned_log, save_state=False)
    # the look-ahead counts down by the second, its length by the minute: bounded memory
    assert _seconds.cache_info().currsize - cached <= 8
    _, plain = run_log(config, base, save_state=False)
    fc_p, fc_0 = planned.of("forecast"), plain.of("forecast")
    assert [f["tick"] for f in fc_p] == [f["tick"] for f in fc_0]
    with_plan = [f for f in fc_p if f["charge_plan"] is not None]
    assert with_plan and all(f["charge_plan"] is None for f in fc_0)
    check_payload("forecast", with_plan[0])
    first = with_plan[0]["tick"]
    assert PLAN_FROM_S <= first <= PLAN_FROM_S + 3
    for f in with_plan:  # counted down in log time, as sent
        p = f["charge_plan"]
        assert (p["duration_s"], p["current_a"]) == (300.0, -300.0)
        if f["tick"] < LOG_S - 2:  # the frames end two seconds before the log
            assert abs(p["start_in_s"] - (CHARGE_AT_S - f["tick"])) <= 2.0, (f["tick"], p)

    def heat_average(f):
        return next(s for s in f["scenarios"] if s["scenario"] == "heat-average")["temps_c"]

    by_tick = {f["tick"]: f for f in fc_0}
    before = [f for f in fc_p if f["tick"] < first]
    assert all(heat_average(f) == heat_average(by_tick[f["tick"]]) for f in before)
    near = next(f for f in with_plan if f["charge_plan"]["start_in_s"] <= 60)
    assert heat_average(near)[-1] > heat_average(by_tick[near["tick"]])[-1] + 0.03
    # the advice looks to the charge's end (390 s ahead at the first plan), the forecast 120 s
    assert all(a["peak_in_s"] <= 120 for a in plain.of("precool"))
    peak_in = {a["tick"]: a["peak_in_s"] for a in planned.of("precool")}
    assert peak_in[first] > 300, peak_in[first]
    health = planned.of("health")[-1]
    assert health["charge_plans"]["ticks"] == len(with_plan) and health["stale_inputs"] == []
    assert plain.of("health")[-1]["charge_plans"]["ticks"] == 0


def test_an_announced_charge_that_cannot_be_one_is_counted_and_left_out(tmp_path):
    config, dbc = _route_config(tmp_path)
    _, bad_log = _log_with_plan(tmp_path, dbc, current_a=250.0)  # a positive "charge"
    _, sink = run_log(config, bad_log, save_state=False)
    assert all(f["charge_plan"] is None for f in sink.of("forecast"))
    plans = sink.of("health")[-1]["charge_plans"]
    assert plans["ticks"] == 0 and plans["rejected"] >= LOG_S - PLAN_FROM_S - 5
    assert "current_a=250" in plans["last_error"]


def test_a_config_that_maps_part_of_a_plan_is_refused_in_one_line(tmp_path):
    _route_config(tmp_path)  # writes config.yaml, which maps all three
    doc = yaml.safe_load((tmp_path / "config.yaml").read_text())
    del doc["signals"]["charge_current_a"]
    path = tmp_path / "partial.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"signals: maps charge_in_s, charge_duration_s but "
                       r"not charge_current_a: a charge plan needs all three"):  # fmt: skip
        load_config(path, env={})
