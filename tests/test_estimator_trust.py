"""How the filter reads an unchanged reading and watches its own model: a band exit, the
trust gate and its consistency figure, and a state saved before them (schema /1) resuming."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import read_drive_log
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.estimation import Estimator, EstimatorConfig
from packtherm.models.units import KELVIN

CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
PACK = PackLayout(160, 5)
NAN = math.nan
DATA = Path(__file__).parent / "data"


def _soaked(sigma_k: float, reading: float = 25.0) -> Estimator:
    est = Estimator(Tecm(CELL, PACK), EstimatorConfig(soak_sigma_k=sigma_k))
    est.step(1.0, 0.0, NAN, 3.3 * 160, reading, 60.0, 25.0)
    return est


def test_an_estimate_out_of_its_band_goes_back_to_the_edge_and_keeps_its_sigma():
    """The reading has not changed: the value has not crossed the edge, but the reading
    does not say how far below it the value is. The estimate is put back on the edge; its
    sigma stays what the model says (pulled there as a measurement tick after tick, it had
    shrunk to millikelvin while the value was 0.1 K below the edge)."""
    est = _soaked(0.1)
    t = est.at.temp_k
    sigmas = []
    for _ in range(30):
        est.x[t] = 25.62 + KELVIN  # the model carries it past the edge each tick
        e = est.step(1.0, 0.0, NAN, NAN, 25.0, 60.0, 25.0)
        sigmas.append(e.temp_sigma_k)
        assert e.temp_c == pytest.approx(25.5, abs=1e-9)
    assert est.counters["band_updates"] == 30 and est.counters["edge_updates"] == 0
    assert min(sigmas) >= 0.099  # a soaked start's 0.1 K, never less


def test_an_old_state_resumes_with_the_heat_factor_at_its_prior():
    """A state saved by packtherm before issue 27 (schema /1, no heat factor): what it had
    learned is kept, the heat factor starts at its prior, and the filter runs on."""
    old = json.loads((DATA / "estimator-state-v1.json").read_text())
    assert old["schema"] == "packtherm.estimator-state/1"
    tecm = Tecm(CELL, PACK, 1.0)
    est = Estimator.from_dict(old, tecm)
    names = list(est.layout.names)
    assert "ln_heat_scale" in names and "ln_heat_scale" not in old["states"]
    for k, name in enumerate(old["states"]):
        assert est.x[names.index(name)] == old["x"][k]
        for j, other in enumerate(old["states"]):
            assert est.P[names.index(name), names.index(other)] == old["P"][k][j]
    h = names.index("ln_heat_scale")
    assert est.x[h] == 0.0 and est.P[h, h] == pytest.approx(est.config.heat_scale_init_sigma**2)
    assert np.count_nonzero(est.P[h]) == 1
    log = read_drive_log(DATA / "reference" / "accuracy" / "ref_bus-160s5p-25c-cooled.csv.gz")
    for k in range(300, 330):
        e = est.step(1.0, log["current_a"][k], NAN, log["voltage_v"][k],
                     round(log["temp_c"][k]), log["soc_pct"][k], log["ambient_c"][k])  # fmt: skip
    assert abs(e.temp_c - log["temp_c"][329]) < 0.1 and e.resets == 0
    assert est.to_dict()["schema"] == "packtherm.estimator-state/2"
    with pytest.raises(ValueError, match="do not match"):
        Estimator.from_dict(old, Tecm(CELL, PACK, 0.0))  # no cooling: another layout
    with pytest.raises(ValueError, match="schema must be"):
        Estimator.from_dict({**old, "schema": "packtherm.estimator-state/0"}, tecm)


def test_consistency_figure_and_distrust_flag_are_carried_and_saved():
    est = _soaked(0.1)
    e = est.estimate
    assert math.isnan(e.consistency_nis) or e.consistency_nis >= 0.0
    assert not e.model_distrusted
    s = est.trust.summary()
    assert s["widenings"] == 0 and s["last_widening"] is None
    # a reading two steps off the soaked start: far outside what P allows
    est.step(1.0, 0.0, NAN, 3.3 * 160, 26.0, 60.0, 25.0)
    e = est.step(1.0, 0.0, NAN, 3.3 * 160, 27.0, 60.0, 25.0)
    s = est.trust.summary()
    assert e.model_distrusted and s["model_distrusted"] and s["widenings"] >= 1
    assert s["last_widening"]["variance_added_k2"] > 0 and "widened" in s["last_widening"]["action"]
    assert e.consistency_nis > 9.0
    back = Estimator.from_dict(json.loads(json.dumps(est.to_dict())), est.tecm)
    assert back.trust.summary() == s
    assert KELVIN == 273.15
