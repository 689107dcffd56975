"""The service's view: Forecaster on an InputHistory, every forecaster and scenario."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from forecast_helpers import HEAT_SPEC, bundled_cell, random_model, tecm_drive

from packtherm.models.cell.tecm import Tecm
from packtherm.models.forecast import Forecaster, ForecastError, InputHistory, NarxSpec
from packtherm.models.forecast.channels import I_AMBIENT
from packtherm.models.forecast.evaluation import TruthStart
from packtherm.models.forecast.scenarios import ScenarioSettings, same_mode_mask
from packtherm.models.forecast.thermal import integrate_heat
from packtherm.models.units import KELVIN


@pytest.fixture(scope="module")
def setup():
    cell = bundled_cell()
    drive = tecm_drive(cell, cooling=1.0, n=900)
    return cell, drive


def _history(drive, upto: int) -> InputHistory:
    h = InputHistory(capacity=700)
    for t in range(upto + 1):
        r = drive.raw[t]
        h.push(*r, drive.temp_c[t])
    return h


def test_tecm_forward_on_true_inputs_reproduces_a_tecm_drive(setup):
    cell, drive = setup
    n0 = 500
    tecm = Tecm(cell, drive.pack, drive.cooling_w_per_k)
    traj = tecm.simulate(drive.time_s, drive.raw[:, 0] / drive.pack.parallel,
                         tecm.rest_state(0.8, 25.0), drive.ambient_c + KELVIN)  # fmt: skip
    state = TruthStart(drive, cell).tecm_state(n0)
    assert state.soc == pytest.approx(traj.soc[n0])
    fc = Forecaster("tecm-forward", cell, drive.pack, drive.cooling_w_per_k)
    f = fc.forecast(_history(drive, n0), drive.temp_c[n0], "oracle",
                    oracle=drive.raw[n0 + 1 : n0 + 121], tecm_state=state)  # fmt: skip
    np.testing.assert_allclose(f.temps_c, drive.temp_c[n0 + 1 : n0 + 121], atol=1e-7)
    assert f.model == "tecm-forward" and f.scenario == "oracle"
    assert f.peak_c == pytest.approx(f.temps_c.max()) and f.temps_c[f.peak_in_s - 1] == f.peak_c
    assert f.horizon_s == 120 and f.compute_s > 0


def test_tecm_forward_reads_the_tecm_state_it_is_given(setup):
    cell, drive = setup
    start = TruthStart(drive, cell)
    fc = Forecaster("tecm-forward", cell, drive.pack, drive.cooling_w_per_k)
    assert fc.needs_tecm_state
    history = _history(drive, 400)
    given = fc.forecast(history, drive.temp_c[400], "recent", tecm_state=start.tecm_state(400))
    rested = fc.forecast(history, drive.temp_c[400], "recent")  # a rested cell at the SOC
    assert not np.allclose(given.temps_c, rested.temps_c)  # the RC branches' state matters


def test_baselines(setup):
    cell, drive = setup
    h = _history(drive, 300)
    p = Forecaster("persistence", cell, drive.pack).forecast(h, 30.0)
    assert np.all(p.temps_c == 30.0) and p.scenario == "-"
    tr = Forecaster("trend", cell, drive.pack).forecast(h, drive.temp_c[300])
    slope = np.polyfit(np.arange(61.0), drive.temp_c[240:301], 1)[0]
    np.testing.assert_allclose(np.diff(tr.temps_c), slope, rtol=1e-9)


def test_narx_heat_average_holds_the_models_own_recent_heat(setup):
    cell, drive = setup
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=cell.thermal_mass_j_per_k)
    model = random_model(spec, seed=3)
    fc = Forecaster(model, cell, drive.pack, drive.cooling_w_per_k)
    n0 = 600
    h = _history(drive, n0)
    f = fc.forecast(h, drive.temp_c[n0], "heat-average")
    block = h.window(fc.history_needed())
    w = fc.settings.heat_window_s
    mask = same_mode_mask(block[-w:, :7], fc.settings)
    assert mask.all()  # this drive never stands on a charger
    heat = fc.narx_window_heat_w(model, block[:, :7], block[:, 7], w)
    expect = integrate_heat(drive.temp_c[n0], np.full(120, heat), np.full(120, drive.raw[n0, I_AMBIENT]),
                            drive.cooling_w_per_k, cell.thermal_mass_j_per_k)  # fmt: skip
    np.testing.assert_allclose(f.temps_c, expect, atol=1e-12)
    assert f.model == "narx-heat" and f.members == 1  # the mean heat only: no replays built
    for sc in ("recent", "hold", "aggressive"):
        g = fc.forecast(h, drive.temp_c[n0], sc)
        assert g.scenario == sc and g.temps_c.shape == (120,) and np.all(np.isfinite(g.temps_c))


def test_heat_average_keeps_a_charge_apart_from_driving(setup):
    """After a terminus charge the driving heat is averaged; on the charger, the charge's."""
    cell, drive = setup
    raw, temps = drive.raw.copy(), drive.temp_c.copy()
    raw[300:420, 0] = -40.0 * drive.pack.parallel  # 2C charge, standing
    raw[300:420, 2] = 0.0
    charged = type(drive)(
        drive.name, "test", drive.pack, drive.cooling_w_per_k, drive.time_s, raw, temps
    )
    fc = Forecaster("tecm-forward", cell, drive.pack, drive.cooling_w_per_k)
    mixed = Forecaster("tecm-forward", cell, drive.pack, drive.cooling_w_per_k,
                       settings=ScenarioSettings(heat_same_mode=False))  # fmt: skip
    for n0, on_charger in ((410, True), (470, False)):
        h = _history(charged, n0)
        block = h.window(fc.history_needed())
        mask = same_mode_mask(block[-200:, :7], fc.settings)
        assert mask.sum() == (111 if on_charger else 80)  # charge ticks 300-419 of the window
        expect = fc._tecm.window_heat_w(block[-201:, :7], block[-201:, 7], mask)
        allheat = fc._tecm.window_heat_w(block[-201:, :7], block[-201:, 7])
        got = fc.forecast(h, temps[n0], "heat-average").temps_c
        ref = fc._tecm.hold_heat(temps[n0], expect, 25.0, 120)
        np.testing.assert_allclose(got, ref, atol=1e-12)
        assert abs(expect - allheat) > 0.05  # the mode changes the held heat
        assert not np.allclose(mixed.forecast(h, temps[n0], "heat-average").temps_c, got)


def test_temperature_form_averages_the_replays(setup):
    cell, drive = setup
    spec = NarxSpec(target="increment", inputs=HEAT_SPEC["inputs"], input_delays=(0, 1),
                    feedback="temp_rel_k", feedback_delays=(1,))  # fmt: skip
    model = random_model(spec, seed=5)
    fc = Forecaster(model, cell, drive.pack, drive.cooling_w_per_k)
    h = _history(drive, 600)
    f = fc.forecast(h, drive.temp_c[600], "heat-average")
    assert f.model == "narx-temperature" and f.members == 2


def test_errors(setup):
    cell, drive = setup
    fc = Forecaster("tecm-forward", cell, drive.pack)
    with pytest.raises(ForecastError, match="no input history"):
        fc.forecast(InputHistory(10), 25.0)
    with pytest.raises(ForecastError, match="unknown scenario"):
        fc.forecast(_history(drive, 50), 25.0, "sunny")
    with pytest.raises(ForecastError, match="oracle"):
        fc.forecast(_history(drive, 50), 25.0, "oracle")
    with pytest.raises(ForecastError, match="unknown forecaster"):
        Forecaster("crystal-ball", cell, drive.pack)


def test_short_history_still_forecasts(setup):
    cell, drive = setup
    spec = NarxSpec(**{**HEAT_SPEC, "input_delays": (0, 1, 2, 3)}, thermal_mass_j_per_k=693.2)
    fc = Forecaster(random_model(spec), cell, drive.pack, drive.cooling_w_per_k)
    h = InputHistory(50)
    h.push(*drive.raw[0], drive.temp_c[0])
    for sc in ("recent", "hold", "aggressive", "heat-average"):
        assert np.all(np.isfinite(fc.forecast(h, drive.temp_c[0], sc).temps_c))


def test_the_runtime_imports_without_torch():
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "import packtherm.models.forecast as f, packtherm.service.commands.evaluate\n"
        "from packtherm.drivers.model_file import load_model\n"
        "assert load_model and f.Forecaster\n"
        "assert sys.modules['torch'] is None\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_learned_factors_scale_a_heat_form_forecasts_heat_and_cooling(setup):
    """`factors`: heat_gain multiplies the model's heat, cooling_scale the hA, in the
    heat-average integration and in the closed loop alike; (1, 1) changes nothing."""
    from packtherm.models.forecast import HeatFactors

    cell, drive = setup
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=cell.thermal_mass_j_per_k)
    fc = Forecaster(random_model(spec, seed=3), cell, drive.pack, drive.cooling_w_per_k)
    n0 = 600
    h = _history(drive, n0)
    start, amb = drive.temp_c[n0], drive.raw[n0, I_AMBIENT]
    oracle = drive.raw[n0 + 1 : n0 + 121]
    for sc in ("heat-average", "oracle"):
        plain = fc.forecast(h, start, sc, oracle=oracle).temps_c
        same = fc.forecast(h, start, sc, oracle=oracle, factors=HeatFactors()).temps_c
        np.testing.assert_array_equal(same, plain)
    block = h.window(fc.history_needed())
    heat = fc.narx_window_heat_w(fc.model, block[:, :7], block[:, 7], fc.settings.heat_window_s)
    got = fc.forecast(h, start, "heat-average", factors=HeatFactors(1.3, 2.0)).temps_c
    expect = integrate_heat(start, np.full(120, 1.3 * heat), np.full(120, amb),
                            2.0 * drive.cooling_w_per_k, cell.thermal_mass_j_per_k)  # fmt: skip
    np.testing.assert_allclose(got, expect, atol=1e-12)
    assert HeatFactors.of(1.2, 1.1, float("nan")) == HeatFactors(pytest.approx(1.32), 1.0)
