"""Driving styles on simulated drivers: the paper's drivers A-D (and the gentle/aggressive
profiles) driven by the vehicle/driver simulator over one bus route, analysed by
`packtherm styles` per district. Aggressive drivers must score higher on the acceleration
component than gentle ones, and the ranking must follow the paper's Table 5."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.drive.driver import PROFILES
from packtherm.models.drive.simulation import run_drive
from packtherm.models.style.features import FEATURE_NAMES, aggressive_mask
from packtherm.models.style.pca import principal_components
from packtherm.service.cli import main

DRIVERS = ("A", "B", "C", "D", "gentle", "aggressive")


@pytest.fixture(scope="module")
def simulated_logs(tmp_path_factory):
    """One route (seed 5, not a calibration seed), six drivers, one CSV each with districts."""
    out = tmp_path_factory.mktemp("drivers")
    vehicle = load_vehicle(bundled("vehicles/city-bus.yaml"))
    cell = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
    tecm = Tecm(cell, PackLayout(vehicle.pack_series, vehicle.pack_parallel))
    shares = {}
    for name in DRIVERS:
        result, districts = run_drive("bus-route", PROFILES[name], vehicle, tecm, 0.9, 25.0, seed=5)
        t = result.table
        shares[name] = float(aggressive_mask(t["accel_mps2"]).mean())
        with (out / f"{name}.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["time_s", "speed_kmh", "accel_mps2", "district"])
            for row in zip(t["time_s"], t["speed_kmh"], t["accel_mps2"], districts, strict=True):
                w.writerow([f"{row[0]:.1f}", f"{row[1]:.4f}", f"{row[2]:.5f}", row[3]])
    return out, shares


def test_aggressive_drivers_score_higher_on_the_acceleration_component(simulated_logs, capsys):
    logs_dir, shares = simulated_logs
    logs = [str(logs_dir / f"{n}.csv") for n in DRIVERS]
    rc = main(["styles", *logs, "--segments", "district", "--out", str(logs_dir / "report")])
    assert rc == 0, capsys.readouterr().err
    report = json.loads((logs_dir / "report" / "report.json").read_text())
    rows = report["features"]
    assert len(rows) == 3 * len(DRIVERS)  # every driver crosses districts A, B, C
    x = np.array([[f[n] for n in FEATURE_NAMES] for f in rows])
    pca = principal_components(x, FEATURE_NAMES)
    k, sign = pca.component_of("mean_accel_mps2")
    assert k < max(1, report["n_components_kaiser"])
    assert sign * report["loadings"]["mean_accel_mps2"][k] > 0.7
    scores = sign * pca.scores(x)[:, k]
    per_driver = {
        name: float(np.mean([s for s, f in zip(scores, rows, strict=True) if f["driver"] == name]))
        for name in DRIVERS
    }
    # Table 3 split on the simulated samples: the aggressive profile really is aggressive.
    assert shares["aggressive"] > shares["gentle"]
    assert per_driver["aggressive"] > per_driver["gentle"]
    # Paper Table 5: C accelerates hardest, B softest of the four bus drivers.
    four = {n: per_driver[n] for n in "ABCD"}
    assert max(four, key=four.get) == "C"
    assert min(four, key=four.get) == "B"
    assert shares["C"] == max(shares[n] for n in "ABCD")
