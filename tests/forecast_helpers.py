"""Drives and small models for the forecaster tests (built in code, seconds to make)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.forecast.dataset import Drive
from packtherm.models.forecast.network import NarxModel, NarxSpec, Normalisation
from packtherm.models.units import KELVIN

REFERENCE = Path(__file__).parent / "data" / "reference" / "accuracy"
# (file stem, pack, hA per cell): the committed physics drives of tests/data/reference
REFERENCE_DRIVES = (
    ("ref_bus-160s5p-15c-insulated", "160S5P", 0.0),
    ("ref_bus-160s5p-25c-cooled", "160S5P", 1.0),
    ("ref_nedc-15c", "160S20P", 0.0),
)
HEAT_SPEC = dict(
    form="heat",
    target="heat_w",
    inputs=("current_cell_a", "current_cell_sq_a2", "power_cell_w", "current_soc_a", "soc"),
    input_delays=(0, 1),
    feedback="temp_rel_k",
    feedback_delays=(1,),
)


def bundled_cell() -> CellParameters:
    return load_cell_parameters(bundled("cells/lfp-20ah.yaml"))


def tecm_drive(
    cell: CellParameters,
    pack: PackLayout | None = None,
    cooling: float = 1.0,
    n: int = 900,
    seed: int = 3,
    ambient_c: float = 25.0,
    split: str = "train",
    name: str = "tecm",
) -> Drive:
    """A TECM-made 1 Hz drive: stop-and-go current bursts with regeneration (160S5P default)."""
    pack = pack or PackLayout(160, 5)
    rng = np.random.default_rng(seed)
    t = np.arange(float(n))
    cell_i = (
        20.0 * np.sin(t / 40.0 + seed)
        + 50.0 * (np.sin(t / 7.0 + seed) > 0.7)
        - 15.0 * (np.sin(t / 9.0) < -0.9)
        + rng.normal(0, 4, n)
    )
    speed = np.clip(30 + 20 * np.sin(t / 30.0), 0, None)
    accel = np.gradient(speed) / 3.6
    tecm = Tecm(cell, pack, cooling)
    traj = tecm.simulate(t, cell_i, tecm.rest_state(0.8, ambient_c), np.full(n, ambient_c + KELVIN))
    raw = np.column_stack(
        [
            cell_i * pack.parallel,
            traj.voltage_v * pack.series,
            speed,
            accel,
            traj.soc,
            np.clip(accel * 40, 0, 100),
            np.full(n, ambient_c),
        ]
    )
    return Drive(name, split, pack, cooling, t, raw, traj.temp_k - KELVIN)


def random_model(spec: NarxSpec, seed: int = 0, scale: float = 0.3) -> NarxModel:
    """A NARX model with random weights and plausible normalisation (for equivalence tests)."""
    rng = np.random.default_rng(seed)
    ni = len(spec.inputs)
    norm = Normalisation(
        in_mean=rng.normal(0, 1, ni),
        in_std=rng.uniform(0.5, 20, ni),
        fb_mean=2.0,
        fb_std=1.5,
        out_mean=0.5 if spec.form == "heat" else 0.0,
        out_std=3.0 if spec.form == "heat" else 0.01,
    )
    h, r = spec.hidden, spec.n_regressors
    return NarxModel(
        spec,
        rng.normal(0, scale, (h, r)),
        rng.normal(0, scale, h),
        rng.normal(0, scale, h),
        float(rng.normal(0, 0.1)),
        norm,
        {"test": True},
    )
