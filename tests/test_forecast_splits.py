"""Splits never leak: whole drives or contiguous blocks, and training reads train/val only."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from forecast_helpers import HEAT_SPEC, bundled_cell, tecm_drive

from packtherm.drivers.csv_log import write_drive_log
from packtherm.drivers.drive_sets import load_manifest
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.forecast.dataset import (
    DatasetError,
    block_splits,
    closed_loop_windows,
    data_hash,
    of_split,
    open_loop_rows,
)
from packtherm.models.forecast.network import NarxSpec


def _write(drive, path):
    r = drive.raw
    write_drive_log(
        path,
        {"time_s": drive.time_s, "speed_kmh": r[:, 2], "accel_mps2": r[:, 3],
         "accel_pedal_pct": r[:, 5], "current_a": r[:, 0], "voltage_v": r[:, 1],
         "soc_pct": r[:, 4] * 100, "temp_c": drive.temp_c, "ambient_c": r[:, 6]},
    )  # fmt: skip


@pytest.fixture(scope="module")
def manifest(tmp_path_factory):
    """Five drives, each with its own ambient (so a row shows which drive it came from)."""
    cell = bundled_cell()
    d = tmp_path_factory.mktemp("manifest")
    entries = []
    plan = [("train", 15.0, "160S5P", 1.0), ("train", 25.0, "160S20P", 0.0), ("val", 35.0, "160S5P", 0.0),
            ("test", 45.0, "160S5P", 1.0), ("test", 40.0, "160S20P", 0.0)]  # fmt: skip
    for k, (split, amb, pack, cooling) in enumerate(plan):
        drive = tecm_drive(cell, PackLayout.parse(pack), cooling, n=400, seed=k, ambient_c=amb)
        _write(drive, d / f"d{k}.csv")
        entries.append({"name": f"d{k}", "csv": f"d{k}.csv", "split": split, "pack": pack,
                        "cooling_w_per_k": cooling, "ambient_c": amb})  # fmt: skip
    (d / "manifest.json").write_text(json.dumps({"drives": entries}))
    return d / "manifest.json"


def test_manifest_gives_each_drive_its_split_pack_and_cooling(manifest):
    drives = load_manifest(manifest)
    assert [d.split for d in drives] == ["train", "train", "val", "test", "test"]
    assert [str(d.pack) for d in drives] == ["160S5P", "160S20P", "160S5P", "160S5P", "160S20P"]
    assert [d.cooling_w_per_k for d in drives] == [1.0, 0.0, 0.0, 1.0, 0.0]
    assert [d.name for d in load_manifest(manifest, ["val"])] == ["d2"]


def test_training_rows_come_from_train_drives_only(manifest):
    drives = load_manifest(manifest)
    spec = NarxSpec(
        **{**HEAT_SPEC, "inputs": ("ambient_c", "current_cell_a")}, thermal_mass_j_per_k=693.2
    )
    rows = open_loop_rows(spec, of_split(drives, "train"))
    assert set(np.unique(rows.x[:, 0])) == {15.0, 25.0}
    w = closed_loop_windows(spec, of_split(drives, "val"), 120, 10)
    assert set(np.unique(w.x_ext[:, :, 0])) == {35.0}


def test_fit_never_reads_the_test_drives(manifest):
    lm = pytest.importorskip("packtherm.models.forecast.train_lm")
    drives = load_manifest(manifest)
    poisoned = [
        dataclasses.replace(d, temp_c=np.full(len(d), np.nan), raw=np.full_like(d.raw, np.nan))
        if d.split == "test"
        else d
        for d in drives
    ]
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2)
    res = lm.fit(spec, poisoned, lm.TrainSettings(restarts=1, lm=lm.LMSettings(max_epochs=4)))
    meta = res.model.metadata["training"]
    assert meta["train_drives"] == ["d0", "d1"] and meta["val_drives"] == ["d2"]
    assert np.isfinite(meta["val_closed_loop_mse_k2"])
    assert np.all(np.isfinite(res.model.w1))
    assert meta["data_sha256"] == data_hash(of_split(drives, "train") + of_split(drives, "val"))


def test_blocks_are_contiguous_disjoint_and_in_time_order(manifest):
    d = load_manifest(manifest)[0]
    blocks = block_splits(d)
    assert [b.split for b in blocks] == ["train", "val", "test"]
    spans = [b.info["block"] for b in blocks]
    assert spans == [[0, 280], [280, 340], [340, 400]]
    np.testing.assert_array_equal(np.concatenate([b.time_s for b in blocks]), d.time_s)
    spec = NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2)
    w = closed_loop_windows(spec, blocks[1:2], 20, 5)  # windows stay inside their block
    assert w.origin.min() >= 1 and w.origin.max() + 20 < len(blocks[1])
    with pytest.raises(DatasetError, match="shares"):
        block_splits(d, (0.5, 0.5, 0.5))


def test_manifest_errors_name_the_problem(manifest, tmp_path):
    doc = json.loads(manifest.read_text())
    doc["drives"][0]["split"] = "holdout"
    bad = manifest.parent / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(DatasetError, match="split 'holdout'"):
        load_manifest(bad)
    doc["drives"][0] = {"name": "d0", "split": "train"}
    bad.write_text(json.dumps(doc))
    with pytest.raises(DatasetError, match="drive 0: bad or missing field"):
        load_manifest(bad)
    (tmp_path / "x.json").write_text("[]")
    with pytest.raises(DatasetError, match="no 'drives' list"):
        load_manifest(tmp_path / "x.json")
