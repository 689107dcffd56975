"""The numpy closed loop equals the torch model to 1e-5 K over 120 steps, in every form."""

from __future__ import annotations

import numpy as np
import pytest
from forecast_helpers import HEAT_SPEC, bundled_cell, random_model, tecm_drive

from packtherm.models.forecast import closed_loop as cl
from packtherm.models.forecast.channels import PAPER_INPUTS
from packtherm.models.forecast.dataset import closed_loop_windows
from packtherm.models.forecast.network import NarxSpec
from packtherm.models.forecast.thermal import heat_from_temperature, integrate_heat

torch = pytest.importorskip("torch")
tn = pytest.importorskip("packtherm.models.forecast.torch_narx")

SPECS = {
    "heat-rel": NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2),
    "heat-abs-2fb": NarxSpec(
        **{**HEAT_SPEC, "feedback": "temp_c", "feedback_delays": (1, 2)}, thermal_mass_j_per_k=693.2
    ),
    "paper": NarxSpec(inputs=PAPER_INPUTS),
    "increment-rel": NarxSpec(
        target="increment",
        inputs=HEAT_SPEC["inputs"],
        input_delays=(0, 1, 3),
        feedback="temp_rel_k",
        feedback_delays=(1,),
    ),
    "level-rel-3fb": NarxSpec(
        inputs=("current_cell_a", "soc"),
        feedback="temp_rel_k",
        feedback_delays=(1, 2, 5),
        input_delays=(0,),
    ),
}


@pytest.fixture(scope="module")
def windows():
    cell = bundled_cell()
    drive = tecm_drive(cell, cooling=1.5, n=700)
    return {
        k: (closed_loop_windows(s, [drive], 120, 37), drive.cooling_w_per_k)
        for k, s in SPECS.items()
    }


@pytest.mark.parametrize("name", SPECS)
def test_numpy_closed_loop_equals_torch(name, windows):
    spec = SPECS[name]
    w, cooling = windows[name]
    # the level form with random weights is far from a temperature model; scale its output
    model = random_model(spec, seed=7, scale=0.4)
    theta = tn.pack(model)
    with torch.no_grad():
        ref = tn.ClosedLoop(spec, model.norm, w)(theta).numpy()
    batch = cl.run_batch(
        model, w.x_ext, w.temp_past_c, w.ambient_past_c, w.ambient_future_c, cooling
    )
    assert ref.shape == batch.shape == (len(w), 120)
    assert np.max(np.abs(batch - ref)) < 1e-5
    for i in range(len(w)):
        one = cl.run_one(model, w.x_ext[i], w.temp_past_c[i], w.ambient_past_c[i],
                         w.ambient_future_c[i], cooling)  # fmt: skip
        assert np.max(np.abs(one - ref[i])) < 1e-5
        assert np.max(np.abs(one - batch[i])) < 1e-9
    assert np.ptp(ref) > 1e-3  # the forecasts move: the comparison is not trivially 0 = 0


def test_affine_path_is_the_sequential_loop(windows):
    """The active-unit iteration (one feedback delay) gives the step-by-step result."""
    for name in ("heat-rel", "increment-rel"):
        w, cooling = windows[name]
        model = random_model(SPECS[name], seed=11, scale=0.8)
        for i in range(len(w)):
            args = (
                model,
                w.x_ext[i],
                w.temp_past_c[i],
                w.ambient_past_c[i],
                w.ambient_future_c[i],
                cooling,
            )
            batch_of_one = cl.run_batch(model, *(a[None] for a in args[1:5]), cooling)[0]
            np.testing.assert_allclose(cl._run_one_affine(*args), batch_of_one, atol=1e-11)


def test_thermal_step_inverts():
    """Heat recovered from a temperature series integrates back to it (cooled and insulated)."""
    rng = np.random.default_rng(2)
    amb = np.full(200, 30.0)
    for cooling in (0.0, 2.0):
        heat = rng.uniform(0, 20, 199)
        temps = integrate_heat(31.0, heat, amb[1:], cooling, 693.2)
        series = np.concatenate([[31.0], temps])
        np.testing.assert_allclose(
            heat_from_temperature(series, amb, cooling, 693.2)[1:], heat, rtol=1e-9
        )
    # 10 W for 100 s on 693.2 J/K, insulated: 1.4426 K
    assert integrate_heat(25.0, np.full(100, 10.0), np.full(100, 25.0), 0.0, 693.2)[
        -1
    ] == pytest.approx(25.0 + 1000 / 693.2, abs=1e-12)
