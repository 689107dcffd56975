"""A quantised sensor that flickers: the watch that tells it apart, and what auto does then."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.estimation import Estimator, EstimatorConfig
from packtherm.models.estimation.sensor import FlickerWatch

CELL = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
PACK = PackLayout(160, 5)
NAN = math.nan


def watched(readings, dt=1.0, window_s=2.0):
    w = FlickerWatch(1.0, window_s)
    return [w.observe(r, dt) for r in readings], w


def test_a_change_undone_within_the_window_is_a_flicker():
    seen, _ = watched([25.0, 26.0, 25.0])
    assert seen == [False, False, True]


@pytest.mark.parametrize(
    "readings",
    [
        [25.0, 26.0, 26.0, 26.0, 25.0],  # undone after 3 s: the temperature turned round
        [25.0, 26.0, NAN, NAN, 25.0],  # readings missing: the time still runs
        [25.0, 26.0, 27.0, 28.0],  # a steady rise
        [25.0, 27.0, 26.0],  # a jump of two steps starts afresh
        [25.0, 25.0, 25.0],
    ],
)
def test_what_is_not_a_flicker(readings):
    seen, _ = watched(readings)
    assert not any(seen)


def test_the_watch_round_trips_through_a_plain_dict():
    _, w = watched([25.0, 26.0])
    again = FlickerWatch(1.0, 2.0)
    again.load(w.to_dict())
    assert again == w and again.observe(25.0, 1.0)


def run_at_rest(cfg: EstimatorConfig, readings, temp_c: float):
    """A pack at rest at `temp_c` (ambient too), one reading per tick."""
    est = Estimator(Tecm(CELL, PACK), cfg)
    v = CELL.ocv_at(0.6, temp_c) * PACK.series
    for r in readings:
        e = est.step(1.0, 0.0, NAN, v, r, 60.0, temp_c)
    return est, e


def flickering(temp_c: float, noise_k: float, ticks: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    return np.round(temp_c + rng.normal(0.0, noise_k, ticks))


def test_auto_turns_soft_at_the_first_flicker_and_edge_stays_edge():
    readings = [25.0] * 5 + [26.0, 25.0] + [25.0] * 5
    est, _ = run_at_rest(EstimatorConfig(), readings, 25.4)
    assert est.counters["flickers"] == 1 and est.counters["band_turned_soft"] == 1
    assert est.to_dict()["band_update"] == "soft"
    est, _ = run_at_rest(EstimatorConfig(band_update="edge"), readings, 25.4)
    assert est.counters["flickers"] == 1 and est.counters["band_turned_soft"] == 0
    assert est.to_dict()["band_update"] == "edge"


def test_a_clean_crossing_keeps_the_edge_update():
    est, e = run_at_rest(EstimatorConfig(), [25.0] * 5 + [26.0] * 10, 25.4)
    assert est.counters["flickers"] == 0 and est.to_dict()["band_update"] == "edge"
    assert e.temp_c == pytest.approx(25.5, abs=0.02)  # the crossing put it on the edge


def test_a_noisy_sensor_near_an_edge_is_read_by_how_often_it_flickers():
    """Truth 25.46 degC, 0.05 K of noise: the edge update takes every toggle for a crossing
    and holds the estimate at the edge; auto, soft from the first flicker, stays near the
    truth (and is told the noise, as a data sheet would)."""
    truth = 25.46
    readings = flickering(truth, 0.05, 600)
    assert 0.05 < np.mean(readings == 26.0) < 0.5
    errors = {}
    for mode in ("auto", "edge"):
        cfg = EstimatorConfig(band_update=mode, sensor_noise_k=0.05)
        _, e = run_at_rest(cfg, readings, truth)
        errors[mode] = abs(e.temp_c - truth)
    assert errors["auto"] < 0.02 and errors["auto"] < 0.5 * errors["edge"]


def test_the_band_update_in_force_survives_a_restart():
    readings = [25.0] * 5 + [26.0, 25.0]
    est, _ = run_at_rest(EstimatorConfig(), readings, 25.4)
    resumed = Estimator.from_dict(est.to_dict(), Tecm(CELL, PACK))
    assert resumed.to_dict()["band_update"] == "soft"
    assert resumed.to_dict()["flicker"] == est.to_dict()["flicker"]
    v = CELL.ocv_at(0.6, 25.4) * PACK.series
    a = est.step(1.0, 0.0, NAN, v, 26.0, 60.0, 25.4)
    b = resumed.step(1.0, 0.0, NAN, v, 26.0, 60.0, 25.4)
    assert a.temp_c == b.temp_c and a.temp_sigma_k == b.temp_sigma_k
    old = est.to_dict()  # a state saved before the watch existed starts it afresh
    del old["flicker"], old["band_update"]
    assert Estimator.from_dict(old, Tecm(CELL, PACK)).to_dict()["band_update"] == "edge"


@pytest.mark.parametrize(
    ("step", "noise", "mode"),
    [(1.0, 0.02, "edge"), (1.0, 0.05, "edge"), (1.0, 0.06, "soft"), (1.0, 0.1, "soft"),
     (0.25, 0.02, "edge"), (0.25, 0.03, "soft"), (0.0, 0.0, "edge")],
)  # fmt: skip
def test_auto_starts_soft_only_for_a_noise_above_both_five_percent_and_the_default(
    step, noise, mode
):
    assert EstimatorConfig(sensor_step_k=step, sensor_noise_k=noise).band_mode == mode
    assert EstimatorConfig(sensor_noise_k=noise, band_update="soft").band_mode == "soft"
