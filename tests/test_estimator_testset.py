"""The estimator's test set (`tools/estimator_testset.py`, committed gzipped under
tests/data/reference/physics): what it holds, that its files are the manifest's, and that
no test drive was tuned on; and the issue-27 targets on two of its test drives (the bench,
`bench/bench_estimator.py`, runs all of them)."""

from __future__ import annotations

import gzip
import hashlib
import json
import sys
from pathlib import Path

import pytest

from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.reference.physics import PHYSICS

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "reference" / "physics"
MANIFEST = json.loads((DATA / "manifest.json").read_text())
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tools"))
import bench_estimator as bench  # noqa: E402
import estimator_testset as testset  # noqa: E402


def test_every_file_is_the_manifests_and_every_cell_loads():
    for row in MANIFEST["drives"]:
        raw = gzip.decompress((DATA / row["csv"]).read_bytes())
        assert hashlib.sha256(raw).hexdigest() == row["sha256"], row["name"]
    for name, c in MANIFEST["physics"].items():
        assert c["factors"] == PHYSICS[name].factors()  # the physics it was made of
        cell = load_cell_parameters(DATA / c["cell"])
        assert hashlib.sha256((DATA / c["cell"]).read_bytes()).hexdigest() == c["cell_sha256"]
        assert cell.capacity_ah == pytest.approx(20.0, rel=1e-3)
        assert all((DATA / f).is_file() for f in c["hppc"])


def test_test_drives_are_apart_from_tuning_and_cover_what_the_issue_asks():
    rows = MANIFEST["drives"]
    assert {r["name"] for r in rows} == {f"{p}/{r.name}" for p, r in testset.drives()}
    tune = {r["seed"] for r in rows if r["split"] == "tune" and r["cycle"] == "bus-route"}
    test = [r for r in rows if r["split"] == "test"]
    assert not tune & {r["seed"] for r in test if r["cycle"] == "bus-route"}
    assert {r["split"] for r in rows if r["physics"] == "lean-electrolyte"} == {"test"}
    assert len(MANIFEST["physics"]) >= 2 and "base" not in MANIFEST["physics"]
    for physics in MANIFEST["physics"]:
        mine = [r for r in test if r["physics"] == physics]
        kinds = {(r["pack"], r["cooling_w_per_k"] > 0) for r in mine}
        assert kinds == {("160S5P", False), ("160S5P", True), ("160S20P", False)}
        assert {r["cycle"] for r in mine} == {"bus-route", "nedc"}
        assert {"gentle", "aggressive"} <= {r["driver"] for r in mine}
        assert min(r["ambient_c"] for r in mine) == 15 and max(r["ambient_c"] for r in mine) == 45
        assert {0.42, 1.0, 2.0} <= {r["cooling_w_per_k"] for r in mine}


@pytest.mark.parametrize(
    "name",
    ["slow-kinetics/bus-5p-aggr-15c-cool0.42-s61", "lean-electrolyte/bus-5p-aggr-15c-ins-s69-x2"],
)
def test_issue_targets_hold_on_physics_the_cell_was_not_identified_on(name):
    """The issue's own cases on two test drives: a cooled (hA 0.42) aggressive route from
    15 degC, where the filter used to put a 0.1 K model error at a band edge into the
    cooling factor and claim a 3 mK sigma, and a long insulated one. Every target of
    `bench.check` holds: never worse than min(open loop, sensor) + 0.01 K, an honest sigma
    for temperature and SOC, case a's high-load figures, case c's bound, 3x and r ratio."""
    test = [r for r in MANIFEST["drives"] if r["split"] == "test"]
    seed, rec = next((k, r) for k, r in enumerate(test) if r["name"] == name)  # the bench's
    cells = {
        rec["physics"]: load_cell_parameters(DATA / MANIFEST["physics"][rec["physics"]]["cell"])
    }
    r = bench.run_drive(rec, DATA, bench.EstimatorConfig(), cells,
                        load_cell_parameters(bench.BUNDLED), seed=seed)  # fmt: skip
    checks = bench.check(r)
    assert [k for k, ok in checks.items() if not ok] == []
    assert len(checks) >= 24  # four cases x five, case a's two, case c's three or four
