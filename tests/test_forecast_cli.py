"""`packtherm train` and `packtherm evaluate` on the committed physics drives; bad input."""

from __future__ import annotations

import csv
import json

import pytest
from forecast_helpers import REFERENCE

from packtherm.service.cli import main

BUS = str(REFERENCE / "ref_bus-160s5p-25c-cooled.csv.gz")
BUS2 = str(REFERENCE / "ref_bus-160s5p-15c-insulated.csv.gz")


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    pytest.importorskip("torch")
    out = tmp_path_factory.mktemp("train") / "m.npz"
    rc = main(["train", BUS, BUS2, "--pack", "160S5P", "--cooling", "1", "--out", str(out),
               "--restarts", "1", "--epochs", "8", "--quiet"])  # fmt: skip
    assert rc == 0
    return out


def test_train_writes_model_and_card(model, capsys):
    card = json.loads(model.with_suffix(".json").read_text())
    assert card["model"] == "narx-heat" and card["spec"]["inputs"][0] == "current_cell_a"
    tr = card["training"]
    assert tr["seeds"] == [1] and len(tr["data_sha256"]) == 64
    assert tr["train_drives"][0].startswith("ref_bus-160s5p-25c-cooled[0:")
    assert card["command"].startswith("packtherm train ") and "--restarts 1" in card["command"]


def test_evaluate_writes_reports_and_figures(model, tmp_path, capsys):
    out = tmp_path / "ev"
    rc = main(["evaluate", BUS, "--pack", "160S5P", "--cooling", "1", "--model", str(model),
               "--out", str(out), "--every", "60", "--quiet"])  # fmt: skip
    assert rc == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "narx-heat 120 s ahead" in line and "oracle MSE" in line
    rep = json.loads((out / "report.json").read_text())
    keys = set(rep["overall"])
    for name in ("oracle", "recent", "hold", "aggressive", "heat-average"):
        assert f"narx-heat|{name}" in keys and f"tecm-forward|{name}" in keys
    assert {"persistence|-", "trend|-"} <= keys
    m = rep["overall"]["narx-heat|oracle"]["120"]
    assert set(m) >= {"max_abs_k", "mean_abs_k", "mse_k2", "r", "skill", "compute_s_median"}
    assert rep["overall"]["persistence|-"]["60"]["skill"] == 0.0
    assert rep["overall"]["tecm-forward|oracle"]["120"]["skill"] > 0.9  # physics on true current
    with (out / "forecasts.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {"time_s", "model", "scenario", "horizon_s", "temp_pred_c"} <= set(rows[0])
    assert {r["horizon_s"] for r in rows} == {"60", "120"}
    r = rows[0]
    assert float(r["time_s"]) == float(r["origin_s"]) + float(r["horizon_s"])
    assert (out / "report.md").read_text().startswith("# Forecast evaluation")
    assert (out / "ref_bus-160s5p-25c-cooled.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", BUS, "--pack", "5P", "--out", "x"], "--pack '5P'"),
        (["evaluate", BUS, "--cooling", "-1", "--out", "x"], "--cooling -1.0"),
        (["evaluate", BUS, "--scenarios", "sunny", "--out", "x"], "--scenarios 'sunny'"),
        (["evaluate", BUS, "--horizons", "120,60", "--out", "x"], "--horizons '120,60'"),
        (["evaluate", "--manifest", "/nonexistent.json", "--out", "x"], "--manifest"),
        (["train", BUS, "--out", "m.txt"], "--out 'm.txt'"),
        (["train", BUS, "--preset", "huge", "--out", "m.npz"], "--preset 'huge'"),
        (
            ["train", BUS, "--inputs", "current_cell_a,wind", "--out", "m.npz"],
            "unknown input(s) wind",
        ),
        (["train", BUS, "--input-delays", "a", "--out", "m.npz"], "--input-delays 'a'"),
        (["train", BUS, "--restarts", "0", "--out", "m.npz"], "--restarts 0"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_a_corrupt_model_is_a_user_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 nonsense")
    assert main(["evaluate", BUS, "--model", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--model" in err and str(bad) in err and len(err.strip().splitlines()) == 1
