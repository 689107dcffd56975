"""Closed-loop cooling: the chiller's min on/off times and coolant lag, the plant's energy
balance with a cooler's heat removal, the advisor's lag-aware power, the oracle against
the thermostat on a small case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packtherm.deploy import PLANT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.cooling.chiller import Chiller, ChillerSpec, ChillerSpecError
from packtherm.models.cooling.loop import CoolingCase, DriveLoad, run_closed_loop
from packtherm.models.cooling.metrics import judge_starts, score
from packtherm.models.cooling.oracle import oracle_schedule
from packtherm.models.cooling.thermostat import Thermostat
from packtherm.models.forecast.precool import assess
from packtherm.models.units import KELVIN

PACK = PackLayout(160, 5)


@pytest.fixture(scope="module")
def plant_cell():
    return load_cell_parameters(bundled(PLANT_CELL))


def test_plant_cell_is_the_test_sets_fast_kinetics_identification(plant_cell):
    from pathlib import Path

    test_set = Path(__file__).parent / "data/reference/physics/fast-kinetics/cell.yaml"
    theirs = load_cell_parameters(test_set).to_dict()
    ours = plant_cell.to_dict()
    theirs.pop("name"), ours.pop("name")
    assert ours == theirs


def test_chiller_holds_its_minimum_on_and_off_times():
    ch = Chiller(ChillerSpec(min_on_s=60.0, min_off_s=60.0))
    on = []
    for t in range(200):
        command = 5000.0 if t < 10 or 70 <= t < 75 else 0.0
        ch.step(command, 1.0)
        on.append(ch.on)
    on = np.array(on)
    assert on[:60].all() and not on[60]  # asked for 10 s, ran 60
    assert not on[60:120].any()  # asked again at 70 s: off held until 120 s, by then unasked
    assert ch.switches == 2
    ch.step(5000.0, 1.0)
    assert ch.on and ch.switches == 3


def test_chiller_output_is_clipped_and_its_cooling_lags_first_order():
    spec = ChillerSpec(max_cooling_w=8000.0, min_cooling_w=1000.0, cop=2.5, coolant_tau_s=90.0)
    ch = Chiller(spec)
    means = [ch.step(20000.0, 1.0) for _ in range(90)]
    assert ch.output_w == 8000.0 and ch.electric_w == pytest.approx(3200.0)
    assert ch.delivered_w == pytest.approx(8000.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    # the mean over each step is the exact integral of the lag: their sum, the energy
    removed = 8000.0 * (90.0 - 90.0 * (1.0 - math.exp(-1.0)))
    assert sum(means) == pytest.approx(removed, rel=1e-12)
    assert ch.electric_j == pytest.approx(3200.0 * 90.0)
    ch2 = Chiller(spec)
    ch2.step(10.0, 1.0)
    assert ch2.output_w == 1000.0  # the least stable output
    with pytest.raises(ChillerSpecError, match="min_cooling_w"):
        ChillerSpec(max_cooling_w=500.0, min_cooling_w=1000.0)


def test_plant_step_conserves_energy_with_a_coolers_heat_removal(plant_cell):
    tecm = Tecm(plant_cell, PACK, 0.0)  # insulated: all heat stays in, all removal leaves
    rng = np.random.default_rng(3)
    state = tecm.rest_state(0.8, 30.0)
    balance_j = 0.0
    for _ in range(600):
        removal = float(rng.uniform(0.0, 12.0))  # W per cell
        res = tecm.step(state, float(rng.uniform(-60, 90)), 1.0, 35.0 + KELVIN, removal_w=removal)
        balance_j += (res.heat_w - removal) * 1.0
        state = res.state
    stored_j = plant_cell.thermal_mass_j_per_k * (state.temp_k - (30.0 + KELVIN))
    assert stored_j == pytest.approx(balance_j, rel=1e-9)
    # with hA, a constant removal at rest settles at ambient - removal / hA
    cooled = Tecm(plant_cell, PACK, 0.5)
    s = cooled.rest_state(0.8, 35.0)
    for _ in range(1500):  # 45 000 s, 32 time constants
        s = cooled.step(s, 0.0, 30.0, 35.0 + KELVIN, removal_w=2.0).state
    assert s.temp_k - KELVIN == pytest.approx(35.0 - 2.0 / 0.5, abs=1e-6)


def test_step_many_removes_the_same_heat_as_step(plant_cell):
    tecm = Tecm(plant_cell, PACK, 0.3)
    s = tecm.rest_state(0.7, 33.0)._replace(current_a=20.0)
    one = tecm.step(s, 60.0, 1.0, 35.0 + KELVIN, removal_w=7.0)
    many = tecm.step_many(
        np.array([s.soc]), np.array([0.0]), np.array([0.0]), np.array([s.temp_k]),
        20.0, 60.0, 1.0, 35.0 + KELVIN, removal_w=7.0,
    )  # fmt: skip
    assert many.temp_k[0] == pytest.approx(one.temp_k, abs=1e-12)
    assert one.temp_k < tecm.step(s, 60.0, 1.0, 35.0 + KELVIN).temp_k


def test_advisor_power_accounts_for_the_coolers_lag_and_its_cooling_now():
    c_pack = 800 * 693.24
    temps = 34.0 + 0.02 * np.arange(1, 121)  # crosses 35 at 50 s
    _, _, _, free = assess(temps, 35.0, c_pack)
    _, _, _, lagged = assess(temps, 35.0, c_pack, cooler_tau_s=90.0)
    t = np.arange(1, 121)
    effective = t + 90.0 * np.expm1(-t / 90.0)
    expected = (c_pack * np.maximum(temps - 35.0, 0.0) / effective).max()
    assert lagged == pytest.approx(expected) and lagged > 2.0 * free
    _, _, _, with_cold_coolant = assess(temps, 35.0, c_pack, 90.0, cooling_now_w=6000.0)
    assert with_cold_coolant < lagged


def _hot_load(n: int = 900) -> DriveLoad:
    """A bus pack's hard work: 4C pulses then a 4C charge, 1 Hz."""
    t = np.arange(n, dtype=float)
    current = np.where((t // 20) % 2 == 0, 400.0, 20.0)
    current[n // 2 :] = -400.0
    zeros = np.zeros(n)
    return DriveLoad(t, current, zeros, zeros, 0.6)


def test_oracle_is_no_worse_than_the_thermostat_and_near_its_bound(plant_cell):
    tecm = Tecm(plant_cell, PACK, 0.1)
    spec = ChillerSpec(max_cooling_w=5000.0)
    case = CoolingCase(ambient_c=40.0, start_c=34.0, limit_c=35.0)
    load = _hot_load()
    thermo = run_closed_loop(tecm, spec, load, case, Thermostat(35.0, spec.max_cooling_w))
    oracle = oracle_schedule(tecm, spec, load, case)
    k_thermo = score(thermo, 35.0).kelvin_minutes_above_limit
    k_oracle = score(oracle.trace, 35.0).kelvin_minutes_above_limit
    assert k_thermo > 0.5  # the case is one the thermostat cannot hold
    assert k_oracle <= k_thermo
    # the relaxation bounds every schedule; the rounded schedule on the true plant is near it
    assert oracle.bound_kmin <= k_oracle + 0.05
    assert k_oracle <= 1.1 * oracle.bound_kmin + 0.05
    starts = judge_starts(tecm, load, case, thermo, spec)
    assert starts and starts[0].came  # the thermostat starts only when the limit is at hand


def test_the_estimator_told_the_coolers_heat_removal_follows_the_cooled_pack(plant_cell):
    """Pipeline.tick(cooling_w=...) -> Estimator.step(cooling_w=...): with the chiller's
    removal in its model the estimate follows the pack; left out, it lags by up to a step
    of the 1 degC sensor (the plant's own cell, so the cooling is the only difference)."""
    from packtherm.models.cooling.oracle import Schedule
    from packtherm.models.estimation import Estimator, EstimatorConfig

    tecm = Tecm(plant_cell, PACK, 0.1)
    n = 900
    t = np.arange(n, dtype=float)
    current = np.where((t // 20) % 2 == 0, 250.0, 20.0)
    load = DriveLoad(t, current, np.zeros(n), np.zeros(n), 0.7)
    case = CoolingCase(ambient_c=40.0, start_c=33.0, limit_c=35.0)
    trace = run_closed_loop(tecm, ChillerSpec(), load, case, Schedule(np.full(n, 6000.0)))
    assert trace.temp_c[-1] < 29.0  # the chiller cooled the pack by more than 4 K
    errors = {}
    for told in (True, False):
        est = Estimator(Tecm(plant_cell, PACK, 0.1), EstimatorConfig(sensor_step_k=1.0))
        err = []
        for k in range(1, n):
            s = trace.states[k]
            volts = PACK.series * tecm.voltage(s)
            cooling = trace.delivered_w[k] if told else 0.0
            r = est.step(1.0, current[k], abs(current[k]), volts, trace.reading_c[k],
                         s.soc * 100.0, 40.0, cooling)  # fmt: skip
            err.append(r.temp_c - trace.temp_c[k])
        errors[told] = float(np.abs(err[-300:]).mean())
    assert errors[True] < 0.02 and errors[False] > 0.2


def test_a_start_with_no_crossing_coming_is_a_false_start_and_its_energy_counted(plant_cell):
    from packtherm.models.cooling.oracle import Schedule

    tecm = Tecm(plant_cell, PACK, 0.1)
    spec = ChillerSpec()
    load = _hot_load()
    case = CoolingCase(ambient_c=25.0, start_c=25.0, limit_c=35.0)  # far below the limit
    commands = np.zeros(len(load.time_s))
    commands[100:220] = 3000.0  # two minutes of cooling at 100 s
    trace = run_closed_loop(tecm, spec, load, case, Schedule(commands))
    (start,) = judge_starts(tecm, load, case, trace, spec, forecast_leads_s={100: 80.0})
    assert start.time_s == 100.0 and not start.came and start.true_lead_s is None
    assert start.forecast_lead_s == 80.0
    assert start.energy_kwh == pytest.approx(3000.0 / spec.cop * 120.0 / 3.6e6, rel=1e-9)
